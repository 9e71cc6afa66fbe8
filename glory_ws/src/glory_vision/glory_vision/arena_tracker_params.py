"""The arena tracker node's parameter table (issue 26; no ROS imports).

One table, :data:`PARAMS`: the node's own rows (the robots, the files, the shared image
topic, the period of /diagnostics; the one-ball tracker's rows where they mean the same,
:data:`glory_vision.tracker_params.NODE_PARAMS`), then one row per field of
:class:`~glory_vision.arena_tracker.ArenaTrackerOptions`: its appearance fields (top level:
``min_stripe_pixels``, ...), the filter's and the search's
(:class:`~glory_vision.tracker.TrackerOptions`: ``gate_chi2``, ...) and the detection's
(``detect.*``, :class:`~glory_vision.detect.DetectOptions`) with the arena's defaults (every
saturated hue is silhouette, 12 candidates a frame), and the stripe orientation's
(``stripes.*``, :class:`~glory_vision.orientation.StripeOptions`, the one-ball tracker's: each
robot's orientation from its own stripes). The ranges live in those dataclasses.

``config/arena_tracker.yaml`` lists every row with its default (test_config.py checks it).
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from typing import Any

from glory_common.params import Param, ParamError, params_of

from glory_vision.arena_tracker import ArenaTrackerOptions
from glory_vision.detect import DetectOptions
from glory_vision.orientation import StripeOptions
from glory_vision.tracker import TrackerConfigError, TrackerOptions
from glory_vision.tracker_params import NODE_PARAMS as TRACKER_NODE_PARAMS

__all__ = [
    'ARENA_DEFAULTS',
    'NODE_NAME',
    'NODE_PARAMS',
    'OPTION_PARAMS',
    'PARAMS',
    'UNUSED_DETECT',
    'arena_options_from_values',
]

#: The node's name, and the section of its params file.
NODE_NAME = 'glory_arena_tracker'

#: The options' defaults (the rows' defaults).
ARENA_DEFAULTS = ArenaTrackerOptions()

_SHARED = {p.name: p for p in TRACKER_NODE_PARAMS}

NODE_PARAMS: list[Param] = [
    Param(
        'arena_robots',
        ['robot1', 'robot2', 'robot3'],
        'the robots tracked, by their namespaces (robot1 .. robot9, each once; each one '
        "/robotK/glory/pose and status); their colours are arena_balls_file's (one robot "
        'without an arena: tracker_node.py)',
        lengths=(1, 2, 3, 4),
        item='str',
    ),
    Param(
        'arena_balls_file',
        '',
        'the robots\' ball appearances YAML ("" = the package default config/arena_balls.yaml)',
    ),
    _SHARED['camera_file'],
    dataclasses.replace(
        _SHARED['source'],
        description="OpenCV source instead of the image topic: the base station's camera "
        '(device index 0, or /dev/videoN; the arena-real profile), a video file or an image '
        'glob; "" = subscribe to image_topic',
    ),
    _SHARED['source_rate'],
    _SHARED['exit_at_end'],
    dataclasses.replace(
        _SHARED['image_topic'],
        default='/camera/image_raw',
        description='input image topic (absolute: the one camera every robot shares)',
    ),
    dataclasses.replace(
        _SHARED['image_reliability'],
        description='QoS reliability of the images: best_effort = the sensor-data QoS; '
        'reliable = no frame lost (the simulator in lockstep publishes reliable)',
    ),
    _SHARED['diagnostics_period'],
]


#: DetectOptions fields the arena's detectors do not read (the red stripe check is off: the
#: stripes are told by their hue, ``disc_appearance``): no rows.
UNUSED_DETECT = ('min_stripe_fraction', 'stripeless_confidence')


def _rows_with_defaults(
    cls: type, defaults: Any, prefix: str = '', exclude: tuple[str, ...] = ()
) -> list[Param]:
    """The rows of ``cls``'s settings, with the values of ``defaults`` as their defaults."""
    return [
        dataclasses.replace(p, name=prefix + p.name, default=getattr(defaults, p.name))
        for p in params_of(cls, exclude=exclude)
    ]


OPTION_PARAMS: list[Param] = (
    params_of(ArenaTrackerOptions)
    + _rows_with_defaults(TrackerOptions, ARENA_DEFAULTS.tracker)
    + _rows_with_defaults(DetectOptions, ARENA_DEFAULTS.tracker.detect, 'detect.', UNUSED_DETECT)
    + _rows_with_defaults(StripeOptions, ARENA_DEFAULTS.tracker.stripes, 'stripes.')
)

PARAMS: list[Param] = NODE_PARAMS + OPTION_PARAMS

_APPEARANCE = frozenset(p.name for p in params_of(ArenaTrackerOptions))
_FILTER = frozenset(p.name for p in params_of(TrackerOptions))
_DETECT = frozenset(p.name for p in params_of(DetectOptions, exclude=UNUSED_DETECT))
_STRIPES = frozenset(p.name for p in params_of(StripeOptions))
_NODE_NAMES = frozenset(p.name for p in NODE_PARAMS)


def arena_options_from_values(
    values: Mapping[str, Any], where: str = 'arena tracker options'
) -> ArenaTrackerOptions:
    """ArenaTrackerOptions from flat row values (``min_stripe_pixels``, ``gate_chi2``,
    ``detect.max_candidates``, ``stripes.min_confidence``, ...); a missing row takes the
    arena's default (not the one-ball tracker's). A name that is no row, or a bad value, is a
    TrackerConfigError naming it."""
    known = (
        _APPEARANCE
        | _FILTER
        | {f'detect.{n}' for n in _DETECT}
        | {f'stripes.{n}' for n in _STRIPES}
    )
    unknown = sorted(set(values) - known - _NODE_NAMES)
    if unknown:
        raise TrackerConfigError(f'{where}: unknown field(s) {unknown}; known: {sorted(known)}')
    detect = {
        k.removeprefix('detect.'): _plain(v) for k, v in values.items() if k.startswith('detect.')
    }
    stripes = {
        k.removeprefix('stripes.'): _plain(v)
        for k, v in values.items()
        if k.startswith('stripes.')
    }
    try:
        dopt = dataclasses.replace(ARENA_DEFAULTS.tracker.detect, **detect)
        sopt = dataclasses.replace(ARENA_DEFAULTS.tracker.stripes, **stripes)
        topt = dataclasses.replace(
            ARENA_DEFAULTS.tracker,
            detect=dopt,
            stripes=sopt,
            **{k: v for k, v in values.items() if k in _FILTER},
        )
        return ArenaTrackerOptions(
            tracker=topt, **{k: v for k, v in values.items() if k in _APPEARANCE}
        )
    except (TypeError, ValueError, ParamError) as exc:
        raise TrackerConfigError(f'{where}: {exc}') from None


def _plain(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v
