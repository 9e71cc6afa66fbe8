"""The tracker node's parameter table and the tracker options file (no ROS imports).

One table, :data:`PARAMS`: the node's own rows (inputs, outputs, periods) and one row per field
of the core's config dataclasses, flattened with the sub-config as a prefix:
``meas_sigma`` (:class:`~glory_vision.tracker.TrackerOptions`), ``detect.min_coverage``
(:class:`~glory_vision.detect.DetectOptions`), ``stripes.min_confidence``
(:class:`~glory_vision.orientation.StripeOptions`). The ranges live in those dataclasses, so the
library enforces them for every user, not only the node.

``config/tracker.yaml`` is the node's ROS params file (``/**/glory_tracker: ros__parameters:``)
listing every row (:data:`DYNAMIC`: the rows ``ros2 param set`` changes while the node runs,
from the next frame on); :func:`load_tracker_options` reads the options out of it (or out of any
file of that layout, or of the plain layout: top-level fields with ``detect:`` and
``stripes:`` mappings) for users without ROS (the planner's in-process missions, the
``detect.py`` script, the benchmarks).
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
import os
from pathlib import Path
from typing import Any

from glory_common.params import Param, ParamError, make_dynamic, params_of, params_section
import yaml

from glory_vision.config_files import default_config_path
from glory_vision.detect import DetectOptions
from glory_vision.orientation import StripeOptions
from glory_vision.tracker import TrackerConfigError, TrackerOptions

__all__ = [
    'DYNAMIC',
    'IMAGE_RELIABILITY',
    'NODE_NAME',
    'NODE_PARAMS',
    'OPTION_PARAMS',
    'PARAMS',
    'SUB_CONFIGS',
    'default_tracker_path',
    'load_tracker_options',
    'options_from_values',
]

#: The node's name, and the section of its params file.
NODE_NAME = 'glory_tracker'

#: Choices of ``image_reliability`` (the same parameter and values as the simulator's).
IMAGE_RELIABILITY = ('best_effort', 'reliable')

#: Sub-configs of TrackerOptions and the prefix of their rows.
SUB_CONFIGS: dict[str, type] = {'detect': DetectOptions, 'stripes': StripeOptions}

NODE_PARAMS: list[Param] = [
    Param('camera_file', '', 'camera calibration YAML ("" = the package default)'),
    Param('ball_file', '', 'ball appearance YAML ("" = the package default)'),
    Param(
        'source',
        '',
        'OpenCV source instead of the image topic: device index (0), video file or image '
        'glob; "" = subscribe to image_topic',
    ),
    Param(
        'source_rate',
        30.0,
        "frames per second read from source (video/images; 0 = the file's own rate)",
        unit='Hz',
        min=0.0,
        max=1000.0,
    ),
    Param('exit_at_end', True, 'exit when a video/image source ends'),
    Param('image_topic', 'camera/image_raw', 'input image topic'),
    Param(
        'image_reliability',
        'best_effort',
        'QoS reliability of the images (input and overlay): best_effort = the sensor-data '
        'QoS; reliable = no frame lost (the simulator in lockstep publishes reliable)',
        choices=IMAGE_RELIABILITY,
    ),
    Param('publish_overlay', False, 'publish the debug overlay image on glory/tracker/overlay'),
    Param(
        'initial_orientation_wxyz',
        [0.0],
        'orientation prior (w, x, y, z) body -> map of the first fix; [0.0] = none',
        min=-1.0,
        max=1.0,
        lengths=(1, 4),
    ),
    Param(
        'diagnostics_period',
        1.0,
        'period of /diagnostics',
        unit='s',
        min=0.01,
        max=3600.0,
    ),
]


def _prefixed(prefix: str, rows: list[Param]) -> list[Param]:
    return [dataclasses.replace(p, name=f'{prefix}.{p.name}') for p in rows]


OPTION_PARAMS: list[Param] = params_of(TrackerOptions) + [
    row for prefix, cls in SUB_CONFIGS.items() for row in _prefixed(prefix, params_of(cls))
]

#: When a changed dynamic row takes effect.
AT_NEXT_FRAME = 'at the next frame'

_THRESHOLD = 'a threshold read at each frame: tune it on the live image'
#: The rows ``ros2 param set`` may change while the node runs, and why that is safe. The rest
#: are read-only: files, topics, QoS and the source are opened at start, the filter's noises
#: and the opening kernel are built into the tracker, the stripe fit's sampling is seeded.
DYNAMIC: dict[str, str] = {
    'diagnostics_period': 'only how often /diagnostics is published',
    'gate_chi2': _THRESHOLD,
    'gate_floor': _THRESHOLD,
    'max_coast_frames': _THRESHOLD,
    'detect.blue_sat_min': _THRESHOLD,
    'detect.blue_val_min': _THRESHOLD,
    'detect.red_sat_min': _THRESHOLD,
    'detect.red_val_min': _THRESHOLD,
    'detect.min_size_ratio': _THRESHOLD,
    'detect.max_size_ratio': _THRESHOLD,
    'detect.max_residual_px': _THRESHOLD,
    'detect.min_coverage': _THRESHOLD,
    'detect.min_edge_contrast': _THRESHOLD,
    'detect.min_edge_fraction': _THRESHOLD,
    'detect.min_confidence': _THRESHOLD,
    'stripes.min_confidence': _THRESHOLD,
}

PARAMS: list[Param] = make_dynamic(NODE_PARAMS + OPTION_PARAMS, AT_NEXT_FRAME, DYNAMIC)

_OPTION_NAMES = frozenset(p.name for p in OPTION_PARAMS)
_NODE_NAMES = frozenset(p.name for p in NODE_PARAMS)


def options_from_values(
    values: Mapping[str, Any], where: str = 'tracker options'
) -> TrackerOptions:
    """TrackerOptions from flat row values (``meas_sigma``, ``detect.min_coverage``, ...).

    A missing row takes the dataclass default; a row that is neither an option nor a node row
    is a TrackerConfigError naming it (a typo is not ignored silently), as is a bad value.
    """
    unknown = sorted(set(values) - _OPTION_NAMES - _NODE_NAMES)
    if unknown:
        raise TrackerConfigError(
            f'{where}: unknown field(s) {unknown}; known: {sorted(_OPTION_NAMES)}'
        )
    sub: dict[str, Any] = {}
    for prefix, cls in SUB_CONFIGS.items():
        kw = {
            k[len(prefix) + 1 :]: _plain(v)
            for k, v in values.items()
            if k.startswith(prefix + '.')
        }
        try:
            sub[prefix] = cls(**kw)
        except (TypeError, ValueError) as exc:
            raise TrackerConfigError(f'{where}: {prefix}: {exc}') from None
    top = {k: v for k, v in values.items() if k in _OPTION_NAMES and '.' not in k}
    try:
        return TrackerOptions(**sub, **top)
    except (TypeError, ValueError, ParamError) as exc:
        raise TrackerConfigError(f'{where}: {exc}') from None


def _plain(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _flatten(data: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        name = f'{prefix}{k}'
        if isinstance(v, Mapping):
            out.update(_flatten(v, name + '.'))
        else:
            out[name] = v
    return out


def default_tracker_path() -> Path:
    """Path of the package's config/tracker.yaml (source tree first, then the share dir)."""
    return default_config_path('tracker.yaml', 'tracker options')


def load_tracker_options(path: str | os.PathLike | None = None) -> TrackerOptions:
    """Tracker options from a YAML file (default: this package's config/tracker.yaml).

    The file is a ROS params file with a ``/**/glory_tracker: ros__parameters:`` section (its node
    rows are skipped), or the plain layout (top-level TrackerOptions fields, ``detect:`` and
    ``stripes:`` mappings). Unknown fields are an error naming the field.
    """
    p = Path(path) if path is not None else default_tracker_path()
    if not p.is_file():
        raise FileNotFoundError(f'tracker options file not found: {p}')
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise TrackerConfigError(f'{p}: not valid YAML: {exc}') from exc
    if not isinstance(data, dict):
        raise TrackerConfigError(f'{p}: top level must be a mapping')
    section = params_section(data, NODE_NAME)
    if section is not None:
        data = dict(section)
    for prefix in SUB_CONFIGS:
        if prefix in data and not isinstance(data[prefix], Mapping):
            raise TrackerConfigError(f'{p}: {prefix}: must be a mapping, got {data[prefix]!r}')
    return options_from_values(_flatten(data), str(p))
