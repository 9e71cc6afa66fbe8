"""The camera calibration file's fields, read and validated (no ROS imports).

The layout is the ROS ``camera_calibration_parsers`` YAML plus ``pose_in_map`` (see
:mod:`glory_vision.camera`); every check raises :class:`CameraConfigError` naming the field
and the value. :class:`glory_vision.camera.CameraModel` validates its values with these
checks at construction and reads the file's layout with :func:`model_fields`.
"""

from __future__ import annotations

from typing import Any

from glory_common.rotations import quat_xyzw_to_matrix
import numpy as np

__all__ = [
    'DISTORTION_MODELS',
    'CameraConfigError',
    'check_distortion',
    'check_matrix',
    'check_rotation',
    'model_fields',
]

#: Supported distortion models and their number of coefficients (ROS names).
#: 'none' (or an empty string) means an ideal pinhole without coefficients.
DISTORTION_MODELS: dict[str, tuple[int, ...]] = {
    'plumb_bob': (5,),  # k1, k2, p1, p2, k3
    'rational_polynomial': (8,),  # k1, k2, p1, p2, k3, k4, k5, k6
    'equidistant': (4,),  # fisheye k1..k4 (cv2.fisheye)
    'none': (0,),
}

# Tolerances of the validation.
_ORTHO_TOL = 1e-6  # |R^T R - I| max element, for rotation matrices
_QUAT_TOL = 1e-3  # | |q| - 1 |, a quaternion further off is an error (else normalised)


class CameraConfigError(ValueError):
    """A camera calibration (file or values) is invalid; the message names field and value."""


def check_matrix(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """``value`` as a finite float matrix of ``shape``; else CameraConfigError naming ``name``."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CameraConfigError(f'{name}: not a numeric matrix: {value!r}') from exc
    if a.size != shape[0] * shape[1]:
        raise CameraConfigError(
            f'{name}: expected {shape[0]}x{shape[1]} = {shape[0] * shape[1]} numbers, '
            f'got {a.size} ({value!r})'
        )
    a = a.reshape(shape)
    if not np.all(np.isfinite(a)):
        raise CameraConfigError(f'{name}: non-finite entries in {a.tolist()}')
    return a


def check_rotation(name: str, R: np.ndarray) -> None:
    """CameraConfigError naming ``name`` unless ``R`` is a rotation (orthonormal, det +1)."""
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > _ORTHO_TOL:
        raise CameraConfigError(
            f'{name}: not orthonormal (max |R^T R - I| = {err:.3g} > {_ORTHO_TOL}): {R.tolist()}'
        )
    det = float(np.linalg.det(R))
    if det < 0:
        raise CameraConfigError(f'{name}: determinant {det:.6f} < 0 (a reflection): {R.tolist()}')


def check_distortion(distortion_model: Any, coefficients: Any) -> tuple[str, np.ndarray]:
    """The distortion model's name ('' is 'none') and its coefficients as a float array, checked
    against :data:`DISTORTION_MODELS`; else CameraConfigError naming the field."""
    model = str(distortion_model).strip()
    if model == '':
        model = 'none'
    if model not in DISTORTION_MODELS:
        raise CameraConfigError(
            f'distortion_model: {distortion_model!r} is not supported; '
            f'use one of {sorted(DISTORTION_MODELS)}'
        )
    try:
        D = np.array(coefficients if coefficients is not None else [], dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise CameraConfigError(f'distortion_coefficients: not numeric: {coefficients!r}') from exc
    if model == 'none' and D.size and np.any(D != 0):
        raise CameraConfigError(
            f'distortion_coefficients: model "none" takes no coefficients, got {D.tolist()}'
        )
    if model == 'none':
        D = np.zeros(0)
    elif D.size not in DISTORTION_MODELS[model]:
        raise CameraConfigError(
            f'distortion_coefficients: model {model!r} needs '
            f'{DISTORTION_MODELS[model][0]} coefficients, got {D.size} ({D.tolist()})'
        )
    if not np.all(np.isfinite(D)):
        raise CameraConfigError(f'distortion_coefficients: non-finite: {D.tolist()}')
    return model, D


def model_fields(data: Any) -> dict[str, Any]:
    """The `CameraModel` arguments read from the YAML dict (camera_calibration_parsers layout
    + ``pose_in_map``); CameraConfigError names a missing or malformed field. The model's
    constructor validates the values themselves."""
    if not isinstance(data, dict):
        raise CameraConfigError(f'top level must be a mapping, got {type(data).__name__}')

    def need(d: dict, key: str, where: str = '') -> Any:
        if key not in d or d[key] is None:
            raise CameraConfigError(f'missing field {where}{key}')
        return d[key]

    def mat(key: str, shape: tuple[int, int] | None) -> np.ndarray:
        m = need(data, key)
        if isinstance(m, dict):
            vals = need(m, 'data', f'{key}.')
            rows, cols = m.get('rows'), m.get('cols')
            if rows is not None and cols is not None:
                if shape is not None and (int(rows), int(cols)) != shape:
                    raise CameraConfigError(
                        f'{key}: rows x cols = {rows}x{cols}, expected {shape[0]}x{shape[1]}'
                    )
                if not isinstance(vals, list) or len(vals) != int(rows) * int(cols):
                    n = len(vals) if isinstance(vals, list) else vals
                    raise CameraConfigError(
                        f'{key}: rows x cols = {rows}x{cols} but data has {n} numbers'
                    )
        else:
            vals = m
        if shape is None:
            return vals
        return check_matrix(key, vals, shape)

    pose = need(data, 'pose_in_map')
    if not isinstance(pose, dict):
        raise CameraConfigError(f'pose_in_map: must be a mapping, got {pose!r}')
    position = check_matrix('pose_in_map.position', need(pose, 'position', 'pose_in_map.'), (1, 3))
    q = check_matrix(
        'pose_in_map.orientation_xyzw', need(pose, 'orientation_xyzw', 'pose_in_map.'), (1, 4)
    ).reshape(4)
    qn = float(np.linalg.norm(q))
    if abs(qn - 1.0) > _QUAT_TOL:
        raise CameraConfigError(
            f'pose_in_map.orientation_xyzw: {q.tolist()} is not a unit quaternion '
            f'(norm {qn:.6f}); give (x, y, z, w) with norm 1'
        )
    try:
        rotation = quat_xyzw_to_matrix(q)
    except ValueError as exc:
        raise CameraConfigError(f'pose_in_map.orientation_xyzw: {exc}') from exc
    model = need(data, 'distortion_model')
    dvals = mat('distortion_coefficients', None)
    return dict(
        width=need(data, 'image_width'),
        height=need(data, 'image_height'),
        K=mat('camera_matrix', (3, 3)),
        D=dvals,
        distortion_model=model,
        R=mat('rectification_matrix', (3, 3)),
        P=mat('projection_matrix', (3, 4)),
        position=position.reshape(3),
        rotation=rotation,
        camera_name=data.get('camera_name', 'overhead') or 'overhead',
    )
