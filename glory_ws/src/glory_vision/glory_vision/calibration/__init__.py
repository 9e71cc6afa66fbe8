"""Calibration of the overhead camera (paper Sec. 3.2): intrinsics and the pose over the floor.

Two steps, both with OpenCV, producing the one :class:`glory_vision.camera.CameraModel` that
the tracker and the simulator's renderer share (``config/camera.yaml``):

1. Intrinsics (camera matrix K and lens distortion D) from images of a planar checkerboard
   (:mod:`.board`, :mod:`.intrinsics`).
2. The pose of the camera optical frame in ``map`` from four or more marked floor points whose
   map coordinates are known (measured on the floor) and whose pixels were read off a raw image
   of the mounted camera (:mod:`.floor_points`, :mod:`.floor_pose`).

:mod:`.synthetic` renders board views and floor points through a known camera, for tests.

Units: metres for the board square and the map coordinates, pixels for image points (OpenCV
convention: the centre of the top-left pixel is (0, 0)), radians elsewhere.

Every bad input raises :class:`CalibrationError` whose message names what is wrong and where
(the image files without a board, the floor points that are collinear or do not fit) and says
what to do. No rclpy import: the script ``scripts/calibrate.py`` is the command-line front end.
"""

from .board import expand_image_paths, find_board, load_images, to_gray
from .errors import CalibrationError
from .floor_points import FloorPoint, check_floor_points, load_floor_points, parse_floor_point
from .floor_pose import FloorPose, estimate_floor_pose, make_camera_model
from .intrinsics import Intrinsics, calibrate_intrinsics, intrinsics_from_camera
from .options import BoardSpec, CalibrationOptions, parse_size
from .synthetic import (
    board_view_poses,
    floor_grid,
    mounted_camera,
    render_board_image,
    seen_floor_points,
)

__all__ = [
    'BoardSpec',
    'CalibrationError',
    'CalibrationOptions',
    'FloorPoint',
    'FloorPose',
    'Intrinsics',
    'board_view_poses',
    'calibrate_intrinsics',
    'check_floor_points',
    'estimate_floor_pose',
    'expand_image_paths',
    'find_board',
    'floor_grid',
    'intrinsics_from_camera',
    'load_floor_points',
    'load_images',
    'make_camera_model',
    'mounted_camera',
    'parse_floor_point',
    'parse_size',
    'render_board_image',
    'seen_floor_points',
    'to_gray',
]
