"""Geometry, rotations and mass properties of Glory (pure functions, plain floats).

Quaternion and rotation functions live in `glory_common.rotations` (the one home); this module
uses its plain-float ``quat_wxyz_*`` functions.

Conventions (project brief): body frame `base_link` at the sphere centre; spoke unit vectors
`SPOKES` (tetrahedron, pairwise dot -1/3); quaternions (w, x, y, z) map body -> map; world
z up, floor z = 0. A weight_position is the distance (m) of a weight from the centre along
its spoke; +1 motor steps move it outward.

Public:
    SPOKES, PRESETS ('identity', 'paper_6_1', 'spoke1_down'), preset_quaternion(name)
    (SPOKES is the one home of the spoke vectors; the shell radius is RobotParams.shell_radius)
    MassProperties, mass_properties(params, weight_positions, com_offset=(0, 0, 0))
    com_offset_world(params, quat, weight_positions, com_offset=(0, 0, 0))
    gravity_moment(params, quat, weight_positions, com_offset=(0, 0, 0), gravity=None)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from glory_common.rotations import Mat3, QuatWxyz, Vec3, quat_wxyz_rotate

from .params import RobotParams

Quat = QuatWxyz

_S2 = math.sqrt(2.0)
_S6 = math.sqrt(6.0)
#: Spoke unit vectors in the body frame (brief convention; Appendix: 109.47 deg apart).
SPOKES: tuple[Vec3, Vec3, Vec3, Vec3] = (
    (0.0, 0.0, 1.0),
    (2.0 * _S2 / 3.0, 0.0, -1.0 / 3.0),
    (-_S2 / 3.0, _S6 / 3.0, -1.0 / 3.0),
    (-_S2 / 3.0, -_S6 / 3.0, -1.0 / 3.0),
)

_H = math.sqrt(0.5)
#: Named initial orientations (w, x, y, z). paper_6_1: s1 -> +z, s2 -> map yz plane (Sec. 6.1);
#: spoke1_down: s1 -> -z (rotation by pi about x).
PRESETS: dict[str, Quat] = {
    'identity': (1.0, 0.0, 0.0, 0.0),
    'paper_6_1': (_H, 0.0, 0.0, _H),
    'spoke1_down': (0.0, 1.0, 0.0, 0.0),
}


def preset_quaternion(name: str) -> Quat:
    """Quaternion (w, x, y, z) of a named orientation preset; KeyError lists the names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise KeyError(
            f'unknown orientation preset {name!r}; known: {", ".join(sorted(PRESETS))}'
        ) from None


def _cylinder_inertia(m: float, radius: float, length: float, centre: float, s: Vec3):
    """Inertia (6 components xx, yy, zz, xy, xz, yz) about the sphere centre of a solid
    cylinder of mass m along unit vector s, its centre `centre` m out; Eqs. (6)-(7)."""
    ia = 0.5 * m * radius * radius  # about its own axis
    it = m * (3.0 * radius * radius + length * length) / 12.0  # transverse, own centre
    d2 = m * centre * centre  # transfer of axis, Eq. (6): I = I_bar + m d^2
    out = []
    for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
        e = 1.0 if i == j else 0.0
        own = it * e + (ia - it) * s[i] * s[j]
        # Eq. (7): the product of inertia about the centre is I_bar_ij - m d_i d_j
        # (tensor sign: I_ij = -sum m x_i x_j off the diagonal).
        out.append(own + d2 * (e - s[i] * s[j]))
    return out


def static_inertia(params: RobotParams) -> tuple[float, ...]:
    """Inertia about the centre of shell + motors + screws (xx, yy, zz, xy, xz, yz), kg m^2.

    Thin shell 2/3 m R^2; motors and screws solid cylinders on the spokes (Eqs. (5)-(7)).
    The tetrahedral set makes this isotropic; computed in full anyway.
    """
    i_shell = 2.0 / 3.0 * params.shell_mass * params.shell_radius**2
    tot = [i_shell, i_shell, i_shell, 0.0, 0.0, 0.0]
    screw_centre = params.spoke_inner + 0.5 * params.spoke_length
    for s in SPOKES:
        for part in (
            _cylinder_inertia(
                params.motor_mass, params.motor_radius, params.motor_length, params.motor_centre, s
            ),
            _cylinder_inertia(
                params.screw_mass, params.screw_radius, params.spoke_length, screw_centre, s
            ),
        ):
            for k in range(6):
                tot[k] += part[k]
    return tuple(tot)


@dataclass(frozen=True)
class MassProperties:
    """Mass properties in the body frame.

    mass: kg. com: centre of mass relative to the sphere centre, m. inertia_centre /
    inertia_com: 3x3 inertia tensors about the centre / about the centre of mass, kg m^2.
    """

    mass: float
    com: Vec3
    inertia_centre: Mat3
    inertia_com: Mat3


def _sym(c: Sequence[float]) -> Mat3:
    xx, yy, zz, xy, xz, yz = c
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


def weights_inertia(params: RobotParams, weight_positions: Sequence[float]):
    """Point-mass weights: (first moment (3), inertia about the centre (6)). Eq. (6)-(7)."""
    m = params.weight_mass
    fx = fy = fz = 0.0
    ixx = iyy = izz = ixy = ixz = iyz = 0.0
    for d, s in zip(weight_positions, SPOKES, strict=True):
        md = m * d
        fx += md * s[0]
        fy += md * s[1]
        fz += md * s[2]
        md2 = md * d
        ixx += md2 * (1.0 - s[0] * s[0])
        iyy += md2 * (1.0 - s[1] * s[1])
        izz += md2 * (1.0 - s[2] * s[2])
        ixy -= md2 * s[0] * s[1]
        ixz -= md2 * s[0] * s[2]
        iyz -= md2 * s[1] * s[2]
    return (fx, fy, fz), (ixx, iyy, izz, ixy, ixz, iyz)


def mass_properties(
    params: RobotParams,
    weight_positions: Sequence[float],
    com_offset: Sequence[float] = (0.0, 0.0, 0.0),
) -> MassProperties:
    """Mass properties for four weight_positions (m along spokes 1..4).

    com_offset: the static centre-of-mass disturbance (body frame, m); it shifts the first
    moment by M * com_offset and leaves the inertia about the centre unchanged.
    Inertia about the centre of mass from Eq. (6)-(7) (transfer of axis, reversed).
    """
    if len(weight_positions) != 4:
        raise ValueError(f'need 4 weight positions, got {len(weight_positions)}')
    M = params.total_mass
    first, iw = weights_inertia(params, weight_positions)
    ist = static_inertia(params)
    io = [a + b for a, b in zip(ist, iw, strict=True)]
    c = tuple(first[i] / M + float(com_offset[i]) for i in range(3))
    cx, cy, cz = c
    c2 = cx * cx + cy * cy + cz * cz
    ig = (
        io[0] - M * (c2 - cx * cx),
        io[1] - M * (c2 - cy * cy),
        io[2] - M * (c2 - cz * cz),
        io[3] + M * cx * cy,
        io[4] + M * cx * cz,
        io[5] + M * cy * cz,
    )
    return MassProperties(mass=M, com=c, inertia_centre=_sym(io), inertia_com=_sym(ig))


def com_offset_world(
    params: RobotParams,
    quat: Sequence[float],
    weight_positions: Sequence[float],
    com_offset: Sequence[float] = (0.0, 0.0, 0.0),
) -> Vec3:
    """Centre of mass relative to the sphere centre in the world frame, m."""
    return quat_wxyz_rotate(quat, mass_properties(params, weight_positions, com_offset).com)


def gravity_moment(
    params: RobotParams,
    quat: Sequence[float],
    weight_positions: Sequence[float],
    com_offset: Sequence[float] = (0.0, 0.0, 0.0),
    gravity: Sequence[float] | None = None,
) -> Vec3:
    """Moment of gravity about the sphere centre in the world frame, N m.

    Eq. (4) generalised to 3-D: M = sum_i m_i r_i x g = M_total c_world x g. With
    g = (0, 0, -g) and only the weights off-centre this is m_w g (-sum y_i, sum x_i, 0).
    gravity: world gravity vector, m/s^2; None -> (0, 0, -params.gravity).
    """
    g = tuple(gravity) if gravity is not None else (0.0, 0.0, -params.gravity)
    M = params.total_mass
    cx, cy, cz = com_offset_world(params, quat, weight_positions, com_offset)
    return (
        M * (cy * g[2] - cz * g[1]),
        M * (cz * g[0] - cx * g[2]),
        M * (cx * g[1] - cy * g[0]),
    )
