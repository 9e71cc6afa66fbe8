"""The Fast DDS profile of every Glory process (``fastdds.xml`` beside this module). No rclpy.

Large camera frames through shared memory, fast discovery and 0.1 s writer heartbeats; the
file says why for each setting. Inert for other RMWs.
"""

from __future__ import annotations

from collections.abc import MutableMapping
import os
from pathlib import Path

DDS_PROFILE = Path(__file__).with_name('fastdds.xml')
ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
DISABLE_ENV = 'GLORY_DDS_PROFILE'


def apply_dds_profile(env: MutableMapping[str, str] | None = None) -> str | None:
    """Point Fast DDS at ``fastdds.xml`` unless the user chose a profile or disabled it.

    Must run before the process creates its first DDS participant (``rclpy.init``); children
    started with ``env`` (default: this process's environment) inherit it. Returns the profile
    in effect (None when disabled and none chosen).
    """
    env = os.environ if env is None else env
    if env.get(DISABLE_ENV, '1') == '0':
        return env.get(ENV)
    if ENV not in env and DDS_PROFILE.is_file():
        env[ENV] = str(DDS_PROFILE)
    return env.get(ENV)
