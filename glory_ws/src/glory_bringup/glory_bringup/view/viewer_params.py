"""The viewer node's parameter table: the server's rows (read-only: the socket is
bound at start), the camera channel's (dynamic: taken at the next frame, `CameraFeed` reads its
settings per frame), the scene and diagnostics rates (dynamic: the next period) and the scene's
rows (read-only: the camera model is loaded at start)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from glory_common.params import Param, ParamError, config_kwargs, make_dynamic, params_of

from .arena_scene import ArenaViewOptions
from .camera_feed import CameraFeedSettings
from .foxglove_server import ViewerServerOptions
from .scene_ros import SCENE_PARAMS

_TABLE: list[Param] = [
    *params_of(ViewerServerOptions),
    *params_of(CameraFeedSettings),
    Param(
        'scene_rate', 10.0, 'scene updates per second', unit='Hz', min=0.0, min_open=True, max=60.0
    ),
    Param('diagnostics_period', 1.0, 'period of /diagnostics', unit='s', min=0.1, max=60.0),
    *SCENE_PARAMS,
    *params_of(ArenaViewOptions),
]
_ONLY_SENT = 'only what is sent to the clients'
#: The camera channel's rows, taken at the next frame, and the rates, from the next period.
NEXT_FRAME = {'jpeg_quality': _ONLY_SENT, 'image_rate': _ONLY_SENT, 'overlay': _ONLY_SENT}
RATES = {'scene_rate': _ONLY_SENT, 'diagnostics_period': 'only how often it is published'}
PARAMS: list[Param] = make_dynamic(
    make_dynamic(_TABLE, 'at the next frame', NEXT_FRAME), 'from the next period', RATES
)


def feed_settings(values: Mapping[str, Any], camera_loaded: bool) -> CameraFeedSettings:
    """The camera channel's settings of ``values`` (ParamError: the overlay without the camera
    calibration, which is loaded at start only when the overlay or the arena is drawn)."""
    settings = CameraFeedSettings(**config_kwargs(CameraFeedSettings, values))
    if settings.overlay and not camera_loaded:
        raise ParamError(
            "parameter 'overlay': true needs the camera calibration, not loaded at start "
            '(draw_arena and overlay were false); restart with overlay on'
        )
    return settings


def stripe_colours(view: ArenaViewOptions) -> Callable[[str], Sequence[float]]:
    """Each arena robot's stripe colour (BGR) from ``arena_balls_file``, loaded when the view
    has an arena (ParamError, one line: the file is bad, or names no such robot)."""
    if not view.arena_robots:
        return lambda robot: ()
    from glory_vision.arena_balls import load_arena_balls
    from glory_vision.ball import BallConfigError

    try:
        balls = load_arena_balls(view.arena_balls_file or None)
        colours = {r: balls.appearance(r).stripe_bgr for r in view.arena_robots}
    except (BallConfigError, OSError, ValueError) as exc:
        raise ParamError(f'arena_robots: {exc} (arena_balls_file)') from None
    return colours.__getitem__
