"""The ARM5E (CSIP Micro ARM 5E) on the Girona500: parameters with sources, forward kinematics,
the Jacobian, the analytic position IK and the CasADi feasibility check.

Joints: q = [slew, shoulder, elbow, roll] (rad). DH convention (standard):
T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), from the DH model of UWSim's g500ARM5.urdf
(DESIGN 4.2); frame 4's origin is the grasp point between the jaws and its z axis the roll
axis. The base frame sits at ``mount_position`` in the vehicle (body) frame, rotated
Rz(``mount_yaw``) = Rz(pi): at q = 0 the arm lies folded back under the hull.

Position IK. The roll does not move the grasp point. The slew turns the vertical plane of the
shoulder and elbow: q1 = atan2(Y, X) (or that plus pi) for a target (X, Y, Z) in the base frame.
In that plane (origin a1 out along the slew direction, axes: the slew direction and the base z)
the grasp point is p = a2 e(phi2) + R(phi2 + phi3) (a3, -d4), phi_i = q_i + theta_i: a two-link
arm with links a2 and L3 = |(a3, -d4)| at the fixed angle beta = atan2(-d4, a3), solved in
closed form (two elbow solutions per slew branch, up to four; those within the limits are kept).
The underactuated arm cannot choose the gripper's direction: the position fixes it.

Frames are 4 x 4 homogeneous matrices as nested lists of scalars in :func:`chain`, so that the
same code runs on floats and on CasADi symbols (the NLP of :class:`Feasibility`). :func:`fk`, the
one a controller calls every tick, is the same product multiplied out by hand into scalar math
(about 3 us against about 40 us for the chain on floats, :func:`fk_chain`, its reference).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from . import ckernel
from . import params as _params
from .gnc import Rzyx, euler_zyx

URDF = "uji-ros-pkg/underwater_simulation uwsim/data/scenes/g500ARM5.urdf (DH model, 2014)"


_p = _params.sourced
_p_pos = _params.POSITIVE


@dataclass(frozen=True)
class ARM5E(_params.Sourced):
    """ARM5E parameters (DESIGN 4.2); vectors are tuples in joint order."""

    dh_a: tuple = _p((0.08052, 0.44278, -0.083, 0.0), "m", "DH link lengths a_i", URDF)
    dh_alpha: tuple = _p((math.pi / 2, 0.0, math.pi / 2, 0.0), "rad", "DH twists alpha_i", URDF)
    dh_d: tuple = _p((0.0, 0.0, 0.0, 0.492536), "m", "DH offsets d_i (d_4 to the grasp point "
                     "between the jaws)", URDF)
    dh_theta: tuple = _p((0.0, 0.139277274, 1.972222055, 0.0), "rad", "DH joint-angle offsets",
                         URDF)
    q_min: tuple = _p((-1.5708, 0.0, 0.0, -math.pi), "rad", "lower joint limits", URDF)
    q_max: tuple = _p((0.5488, 1.58665, 2.15294, math.pi), "rad", "upper joint limits", URDF)
    rate_max: tuple = _p((0.3, 0.3, 0.3, 1.5), "rad/s", "joint rate limits",
                         "chosen (DESIGN 4.2; the PANDORA arm's URDF gives 0.05 to 0.08 rad/s "
                         "for a slower arm)", min=_p_pos)
    servo_time_constant: float = _p(0.1, "s", "first-order response of each joint servo",
                                    "chosen", min=_p_pos)
    jaw_min: float = _p(-0.05816, "rad", "jaw opening, closed", URDF)
    jaw_max: float = _p(1.337696, "rad", "jaw opening, fully open", URDF)
    jaw_stroke_time: float = _p(2.0, "s", "time for the full jaw stroke", "chosen (DESIGN 4.2)",
                                min=_p_pos)
    mount_position: tuple = _p((0.55, 0.0, 0.50), "m", "arm base in the vehicle frame",
                               "chosen: under the front of the hull (DESIGN 4.2)")
    mount_yaw: float = _p(math.pi, "rad", "arm base rotation Rz about the vehicle z axis",
                          "UWSim g500ARM5.urdf (arm folded back at q = 0)")

    def check(self) -> None:
        """Raise ValueError with the field and the reason if a value cannot be used."""
        bad = []
        if any(lo >= hi for lo, hi in zip(self.q_min, self.q_max)):
            bad.append("q_min must be below q_max for every joint")
        if min(self.rate_max) <= 0 or self.servo_time_constant <= 0 or self.jaw_stroke_time <= 0:
            bad.append("rate_max, servo_time_constant and jaw_stroke_time must be > 0")
        if self.jaw_min >= self.jaw_max:
            bad.append("jaw_min must be below jaw_max")
        if any(len(v) != 4 for v in (self.dh_a, self.dh_alpha, self.dh_d, self.dh_theta,
                                     self.q_min, self.q_max, self.rate_max)):
            bad.append("DH, limit and rate vectors need 4 entries")
        if bad:
            raise ValueError("ARM5E parameters: " + "; ".join(bad))

    # derived constants of the planar two-link problem
    @property
    def L3(self) -> float:
        return math.hypot(self.dh_a[2], self.dh_d[3])

    @property
    def beta(self) -> float:
        return math.atan2(-self.dh_d[3], self.dh_a[2])

    def within_limits(self, q, tol: float = 1e-12) -> bool:
        return all(lo - tol <= x <= hi + tol for x, lo, hi in zip(q, self.q_min, self.q_max))


# ------------------------------------------------------------------------ forward kinematics
def dh(a, alpha, d, theta, cos=math.cos, sin=math.sin):
    """T = Rz(theta) Tz(d) Tx(a) Rx(alpha) as nested lists (alpha a number)."""
    ct, st = cos(theta), sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return [[ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0]]


def _mul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def mount(p: ARM5E):
    """T_B0: the arm's base frame in the vehicle frame (nested lists)."""
    c, s = math.cos(p.mount_yaw), math.sin(p.mount_yaw)
    x, y, z = p.mount_position
    return [[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, z], [0.0, 0.0, 0.0, 1.0]]


def chain(p: ARM5E, q, cos=math.cos, sin=math.sin):
    """Frames T_B1 .. T_B4 in the vehicle frame (nested lists); works on CasADi symbols."""
    T = mount(p)
    frames = []
    for i in range(4):
        T = _mul(T, dh(p.dh_a[i], p.dh_alpha[i], p.dh_d[i], q[i] + p.dh_theta[i], cos, sin))
        frames.append(T)
    return frames


JAW_LENGTH = 0.12  # m: the jaws, the last part of d_4 before the grasp point (chosen)


def link_points(p: ARM5E, q) -> np.ndarray:
    """The ends of the arm's five links in the vehicle frame (6, 3): the base, the shoulder,
    the elbow, the wrist, the jaws' root (JAW_LENGTH before the grasp point), the grasp point;
    the links run base to shoulder, the upper arm, the elbow, the forearm, the jaws."""
    frames = chain(p, [float(x) for x in q])
    pts = [np.array(mount(p))[:3, 3]] + [np.array(T)[:3, 3] for T in frames]
    wrist = np.array(frames[3])
    pts.insert(4, wrist[:3, 3] - JAW_LENGTH * wrist[:3, 2])
    return np.array(pts)


def fk_chain(p: ARM5E, q) -> np.ndarray:
    """X_BE by the generic :func:`chain` on floats, (4, 4): the reference of :func:`fk`."""
    return np.array(chain(p, [float(x) for x in q])[-1], dtype=float)


_FK_CONSTANTS: dict = {}  # id(p) -> (p, constants of fk); p kept so that the id stays its own


def _fk_constants(p: ARM5E) -> tuple:
    """What :func:`fk` needs of p alone: the joint offsets (the mount's yaw folded into the
    first), a_i, d_i, cos and sin of alpha_i, the mount position. Cached per instance by id: a
    lookup costs 0.05 us where hashing the dataclass (functools.lru_cache) costs 0.5 us."""
    e = _FK_CONSTANTS.get(id(p))
    if e is not None and e[0] is p:
        return e[1]
    a, al, d, th = p.dh_a, p.dh_alpha, p.dh_d, p.dh_theta
    k = (float(th[0] + p.mount_yaw), float(th[1]), float(th[2]), float(th[3]),
         *(float(x) for x in a), *(float(x) for x in d),
         *(f(float(x)) for x in al for f in (math.cos, math.sin)),
         *(float(x) for x in p.mount_position))
    if len(_FK_CONSTANTS) >= 64:
        _FK_CONSTANTS.clear()
    _FK_CONSTANTS[id(p)] = (p, k)
    return k


def fk(p: ARM5E, q) -> np.ndarray:
    """X_BE: the end-effector (grasp point) frame in the vehicle frame, (4, 4).

    The product mount(p) T_1 T_2 T_3 T_4 of :func:`chain`, multiplied out: each DH transform
    Rz(phi) Tz(d) Tx(a) Rx(alpha) acts on the columns (x, y, z, o) of the frame before it as
    x' = c x + s y, u = c y - s x, o' = o + d z + a x', y' = ca u + sa z, z' = ca z - sa u; the
    mount's Rz(yaw) merges with the first joint's Rz. Any DH values and mount; equal to
    :func:`fk_chain` to rounding (tests)."""
    e = _FK_CONSTANTS.get(id(p))
    (t1, t2, t3, t4, a1, a2, a3, a4, d1, d2, d3, d4, ca1, sa1, ca2, sa2, ca3, sa3, ca4, sa4,
     mx, my, mz) = e[1] if e is not None and e[0] is p else _fk_constants(p)
    if type(q) is np.ndarray:
        q = q.tolist()  # Python floats: arithmetic on numpy scalars costs several times more
    cos, sin = math.cos, math.sin
    # frame 1: Rz(yaw + q1 + theta1) Tz(d1) Tx(a1) Rx(alpha1) at the mount position
    g = q[0] + t1
    c, s = cos(g), sin(g)
    xx, xy = c, s                                   # x1 = (c, s, 0)
    yx, yy, yz = -ca1 * s, ca1 * c, sa1
    zx, zy, zz = sa1 * s, -sa1 * c, ca1
    ox, oy, oz = mx + a1 * c, my + a1 * s, mz + d1
    # frame 2 (x1 has no z component)
    g = q[1] + t2
    c, s = cos(g), sin(g)
    xx, xy, xz, ux, uy, uz = (c * xx + s * yx, c * xy + s * yy, s * yz,
                              c * yx - s * xx, c * yy - s * xy, c * yz)
    ox, oy, oz = ox + d2 * zx + a2 * xx, oy + d2 * zy + a2 * xy, oz + d2 * zz + a2 * xz
    yx, yy, yz, zx, zy, zz = (ca2 * ux + sa2 * zx, ca2 * uy + sa2 * zy, ca2 * uz + sa2 * zz,
                              ca2 * zx - sa2 * ux, ca2 * zy - sa2 * uy, ca2 * zz - sa2 * uz)
    # frame 3
    g = q[2] + t3
    c, s = cos(g), sin(g)
    xx, xy, xz, ux, uy, uz = (c * xx + s * yx, c * xy + s * yy, c * xz + s * yz,
                              c * yx - s * xx, c * yy - s * xy, c * yz - s * xz)
    ox, oy, oz = ox + d3 * zx + a3 * xx, oy + d3 * zy + a3 * xy, oz + d3 * zz + a3 * xz
    yx, yy, yz, zx, zy, zz = (ca3 * ux + sa3 * zx, ca3 * uy + sa3 * zy, ca3 * uz + sa3 * zz,
                              ca3 * zx - sa3 * ux, ca3 * zy - sa3 * uy, ca3 * zz - sa3 * uz)
    # frame 4, the grasp point
    g = q[3] + t4
    c, s = cos(g), sin(g)
    xx, xy, xz, ux, uy, uz = (c * xx + s * yx, c * xy + s * yy, c * xz + s * yz,
                              c * yx - s * xx, c * yy - s * xy, c * yz - s * xz)
    return np.array((xx, ca4 * ux + sa4 * zx, ca4 * zx - sa4 * ux, ox + d4 * zx + a4 * xx,
                     xy, ca4 * uy + sa4 * zy, ca4 * zy - sa4 * uy, oy + d4 * zy + a4 * xy,
                     xz, ca4 * uz + sa4 * zz, ca4 * zz - sa4 * uz, oz + d4 * zz + a4 * xz,
                     0.0, 0.0, 0.0, 1.0), dtype=float).reshape(4, 4)


def jacobian(p: ARM5E, q) -> np.ndarray:
    """Geometric Jacobian (6, 4) of the grasp point in the vehicle frame: [v; omega] = J q_dot."""
    frames = [mount(p)] + chain(p, [float(x) for x in q])
    o_e = np.array([frames[-1][r][3] for r in range(3)])
    J = np.zeros((6, 4))
    for i in range(4):
        z = np.array([frames[i][r][2] for r in range(3)])
        o = np.array([frames[i][r][3] for r in range(3)])
        J[:3, i] = np.cross(z, o_e - o)
        J[3:, i] = z
    return J


# The grasp frame G: DH frame 4 turned by Ry(-pi/2), so that its x axis is the approach axis
# (frame 4's z, the roll axis), its z axis the axis the jaws close along (frame 4's -x) and, with
# the gripper pointing straight ahead (slew 0, shoulder + elbow near 2.6 rad), G is the vehicle
# frame's orientation: a grasp is near the identity, and the wrist roll is G's roll.
R_4G = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def grasp_frame(T4) -> np.ndarray:
    """The grasp frame G (4, 4) of DH frame 4 (from :func:`fk`): same origin, R = R_4 R_4G."""
    G = np.array(T4, dtype=float)
    G[:3, :3] = G[:3, :3] @ R_4G
    return G


def grasp_pose(p: "ARM5E", q) -> np.ndarray:
    """x_be: the grasp frame in the vehicle frame as (x, y, z, roll, pitch, yaw)."""
    return pose_vector(grasp_frame(fk(p, q)))


def pose_vector(T) -> np.ndarray:
    """(x, y, z, roll, pitch, yaw) of a homogeneous transform (ZYX Euler angles)."""
    T = np.asarray(T)
    return np.concatenate([T[:3, 3], euler_zyx(T[:3, :3])])


def pose_matrix(x) -> np.ndarray:
    """The homogeneous transform of (x, y, z, roll, pitch, yaw)."""
    T = np.eye(4)
    T[:3, :3] = Rzyx(x[3], x[4], x[5])
    T[:3, 3] = x[:3]
    return T


# ------------------------------------------------------------------------ analytic IK
def _into(angle: float, lo: float, hi: float, tol: float = 1e-12) -> float | None:
    """angle + 2 pi k inside [lo, hi] (with tolerance), or None."""
    k = math.ceil((lo - tol - angle) / (2 * math.pi))
    a = angle + 2 * math.pi * k
    return a if a <= hi + tol else None


def ik_position(p: ARM5E, target, tol: float = 1e-12) -> list:
    """Every (slew, shoulder, elbow) within the limits that puts the grasp point at ``target``
    (vehicle frame, m). An empty list when there is none (out of reach or out of limits)."""
    x, y, z = float(target[0]), float(target[1]), float(target[2])
    mx, my, mz = p.mount_position
    c, s = math.cos(p.mount_yaw), math.sin(p.mount_yaw)
    X = c * (x - mx) + s * (y - my)       # R_mount^T (p - t_mount)
    Y = -s * (x - mx) + c * (y - my)
    Z = z - mz
    a1, a2 = p.dh_a[0], p.dh_a[1]
    L3, beta = p.L3, p.beta
    th2, th3 = p.dh_theta[1], p.dh_theta[2]
    lo, hi = p.q_min, p.q_max
    out = []
    base = math.atan2(Y, X)
    rho = math.hypot(X, Y)
    for q1_raw, sign in ((base, 1.0), (base + math.pi, -1.0)):
        q1 = _into(q1_raw, lo[0], hi[0], tol)
        if q1 is None:
            continue
        u, v = sign * rho - a1, Z           # the target in the shoulder-elbow plane
        cpsi = (u * u + v * v - a2 * a2 - L3 * L3) / (2 * a2 * L3)
        if cpsi > 1 + tol or cpsi < -1 - tol:
            continue
        cpsi = max(-1.0, min(1.0, cpsi))
        for psi in {math.acos(cpsi), -math.acos(cpsi)}:
            phi2 = math.atan2(v, u) - math.atan2(L3 * math.sin(psi), a2 + L3 * math.cos(psi))
            q2 = _into(phi2 - th2, lo[1], hi[1], tol)
            q3 = _into(psi - beta - th3, lo[2], hi[2], tol)
            if q2 is not None and q3 is not None:
                out.append((min(max(q1, lo[0]), hi[0]), min(max(q2, lo[1]), hi[1]),
                            min(max(q3, lo[2]), hi[2])))
    return out


def wrist_roll(p: ARM5E, q123, x_axis_d, q4_now: float = 0.0,
               period: float = math.pi, headroom: float = 0.0) -> float:
    """:func:`wrist_rolls`' choice nearest to the present roll ``q4_now``."""
    return wrist_rolls(p, q123, x_axis_d, period, headroom)(q4_now)


def wrist_rolls(p: ARM5E, q123, x_axis_d, period: float = math.pi, headroom: float = 0.0):
    """The roll that turns the gripper's x axis nearest to ``x_axis_d`` (vehicle frame) about
    the roll axis: of its equivalents modulo ``period`` within the limits, the one nearest to
    the present roll ``q4_now``. The default period, pi, is the two-jaw gripper's symmetry (a
    half turn gives the same grasp): from the middle of its range the wrist turns a quarter turn
    at most to match an orientation; 2 pi tells the jaws apart.

    ``headroom`` (rad) keeps the choice that far inside the limits where an equivalent is
    (with the wrist's 2 pi range and a period of pi, one always is while headroom <= pi / 2):
    an orientation whose nearest equivalent lies just past a limit is then met by the other,
    a half turn away, instead of by a roll clipped at the limit.

    Returns the choice as a function of the roll to be nearest to, so that one orientation's
    equivalents serve several references (the kinematics computed once)."""
    T3 = chain(p, [q123[0], q123[1], q123[2], 0.0])[2]
    x3 = np.array([T3[r][0] for r in range(3)])
    y3 = np.array([T3[r][1] for r in range(3)])
    xd = np.asarray(x_axis_d, dtype=float)
    q4 = math.atan2(float(xd @ y3), float(xd @ x3))
    lo, hi = p.q_min[3], p.q_max[3]
    k0 = math.floor((lo - q4) / period)
    options = [q4 + k * period for k in range(k0, k0 + int(math.ceil((hi - lo) / period)) + 2)]
    options = [a for a in options if lo <= a <= hi]
    inside = [a for a in options if lo + headroom <= a <= hi - headroom]
    options = inside or options
    if not options:
        clipped = min(max(q4, lo), hi)
        return lambda near: clipped
    return lambda near: min(options, key=lambda a: abs(a - near))


def nearest(solutions, q) -> tuple | None:
    """The solution nearest to the joints q (first three), or None."""
    if not solutions:
        return None
    return min(solutions, key=lambda s: sum((a - b) ** 2 for a, b in zip(s, q)))


# ------------------------------------------------------------------------ CasADi feasibility
@dataclass
class Feasible:
    """The answer of :class:`Feasibility`: whether the target is reachable, the nearest
    reachable joints, the residual target - FK(q) (vehicle frame, m), its norm, the NLP solves
    it took (0: answered by the analytic IK) and their SQP iterations in all (None from the
    compiled solver, which keeps no statistics)."""

    reachable: bool
    q: np.ndarray
    residual: np.ndarray
    distance: float
    solves: int
    iterations: int | None = None


_SQP_OPTIONS = {"qpsol": "qrqp", "hessian_approximation": "exact",
                "convexify_strategy": "eigen-clip", "max_iter": 100, "tol_pr": 1e-14,
                "tol_du": 1e-14, "min_step_size": 1e-16, "print_time": False,
                "print_iteration": False, "print_header": False, "print_status": False,
                "error_on_fail": False,
                "qpsol_options": {"print_iter": False, "print_header": False,
                                  "error_on_fail": False}}


def feasibility_nlp(p: ARM5E, name: str = "arm5e_feasibility"):
    """The feasibility NLP as a CasADi ``sqpmethod`` solver named ``name``: x = q (4,), p =
    (target (3,), R_d row-major (9,), w), f = |FK_pos(q) - target|^2 + w |R(q) - R_d|_F^2; the
    bounds are the solve's arguments."""
    import casadi as ca
    q = ca.SX.sym("q", 4)
    target = ca.SX.sym("target", 3)
    R_d = ca.SX.sym("R_d", 9)         # row-major
    w = ca.SX.sym("w")
    T = chain(p, [q[i] for i in range(4)], ca.cos, ca.sin)[-1]
    pos = ca.vertcat(T[0][3], T[1][3], T[2][3])
    R = ca.vertcat(*[T[i][j] for i in range(3) for j in range(3)])
    f = ca.sumsqr(pos - target) + w * ca.sumsqr(R - R_d)
    return ca.nlpsol(name, "sqpmethod", {"x": q, "p": ca.vertcat(target, R_d, w), "f": f},
                     _SQP_OPTIONS)


def kinematics_key(p: ARM5E) -> str:
    """A short digest of the kinematics (the DH table and the mount): the name's part of a
    compiled kernel that bakes them in, so that each set of them has its own."""
    key = repr(tuple(float(x) for x in (*p.dh_a, *p.dh_alpha, *p.dh_d, *p.dh_theta,
                                        p.mount_yaw, *p.mount_position)))
    return hashlib.sha256(key.encode()).hexdigest()[:10]


def feasibility_kernel_name(p: ARM5E) -> str:
    """The compiled solver's name (the joint limits are its arguments)."""
    return "arm5e_feasibility_" + kinematics_key(p)


def feasibility_artifacts() -> dict:
    """The compiled solver for the default ARM5E, to ship inside an FMU (none without a C
    compiler: the unit then runs CasADi's own, about 7 times slower)."""
    p = ARM5E()
    try:
        return ckernel.artifacts(feasibility_kernel_name(p), partial(feasibility_nlp, p))
    except ckernel.KernelError:
        return {}


class Feasibility:
    """The nearest reachable grasp point: min over q within the limits of
    |FK_pos(q) - target|^2 + w |R(q) - R_d|_F^2.

    - Position only (w = 0) and a target the analytic IK reaches within the limits: of its
      solutions the one nearest to ``q0``, with ``q0``'s roll (the position does not depend on
      it); exact, and no NLP.
    - Otherwise CasADi's SQP (``sqpmethod`` with its ``qrqp`` QP solver, built once), from five
      spread starts in turn (the middle of the joint box first), keeping the best and stopping
      at the first within ``tol``, so that a local minimum of the folded arm does not pass for
      the nearest point. With an orientation weight (w > 0) one solve goes first: from the
      analytic solution nearest to ``q0`` with the wrist rolled toward ``R_d`` when the
      position is reachable, else from ``q0``.

    The solver runs compiled (``compiled``, the default): CasADi's generated C of the same
    ``sqpmethod`` (:mod:`models.lib.ckernel`; shipped in ``shipped_dir``, else built and
    cached), the same answers bit for bit (tested) at about 33 us a solve against 240 us
    (issue 29: a vehicle lost in the realistic world spends most of its steps beyond reach,
    five solves a step); without a C compiler CasADi's own runs.

    For the position alone ``q0`` is no warm start of the NLP (issue 11; ``valvesim bench
    arm``). From joints 0.05 rad from a solution a solve took 4 SQP iterations where the cold
    one took 6 (a solve cost about 50 us at zero iterations, then about 20 us an iteration, in
    CasADi's own solver), but a reachable target needs no NLP at all. Beyond reach a residual
    above ``tol`` is the rule, so the spread starts always ran after the solve from ``q0`` and
    made the answer (over 1000 targets beyond reach a solve from a random ``q0`` never came
    nearer than they did, and warm-starting the multipliers, lam_x0, saved no iterations): it
    cost one solve more. The answer beyond reach does not depend on ``q0``. With w > 0 ``q0``
    (or the analytic solution nearest to it) is still the first start. :meth:`nlp` is the NLP
    alone, as before issue 11.
    """

    def __init__(self, p: ARM5E, tol: float = 1e-6, compiled: bool = True,
                 shipped_dir=None):
        self.p = p
        self.tol = tol
        self.lbx = np.array(p.q_min)
        self.ubx = np.array(p.q_max)
        mid = 0.5 * (self.lbx + self.ubx)
        span = self.ubx - self.lbx
        self.starts = [mid] + [mid + 0.35 * span * np.array(s) for s in
                               ((1, 1, 1, 0), (-1, 1, -1, 0), (1, -1, -1, 0), (-1, -1, 1, 0))]
        self.kernel = self.solver = None
        if compiled:
            self.kernel = ckernel.load(feasibility_kernel_name(p), partial(feasibility_nlp, p),
                                       shipped_dir=shipped_dir)
        if self.kernel is not None:
            # the solver's arguments: x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0; x out first
            self._x0, self._p, lbx, ubx, _, _, self._lam, _ = self.kernel.inputs
            lbx[:], ubx[:] = self.lbx, self.ubx
            self._x = self.kernel.outputs[0]
        else:
            self.solver = feasibility_nlp(p)

    @staticmethod
    def _pvec(target, R_d, w_orientation):
        Rd = np.eye(3) if R_d is None else np.asarray(R_d, dtype=float)
        return np.concatenate([target, Rd.ravel(), [float(w_orientation)]])

    def _solve(self, x0, pvec):
        """(q, its SQP iterations or None from the compiled solver) of one solve."""
        if self.kernel is not None:
            self._x0[:], self._p[:], self._lam[:] = x0, pvec, 0.0
            try:
                self.kernel()
                return self._x.copy(), None
            except ckernel.KernelError:
                # the generated code stops with an error where CasADi's own returns its last
                # iterate (the Hessian's eigenvalue iteration not converging, with w > 0):
                # that solve by CasADi's own, for the same answer
                if self.solver is None:
                    self.solver = feasibility_nlp(self.p)
        r = self.solver(x0=x0, p=pvec, lbx=self.lbx, ubx=self.ubx)
        q = np.array(r["x"], dtype=float).ravel()
        try:
            return q, int(self.solver.stats().get("iter_count", 0))
        except RuntimeError:  # that failure leaves CasADi without statistics
            return q, None

    def _answer(self, target, q, solves: int, iterations) -> Feasible:
        res = target - fk(self.p, q)[:3, 3]
        d = math.hypot(*res.tolist())
        return Feasible(reachable=d <= self.tol, q=q, residual=res, distance=d, solves=solves,
                        iterations=iterations)

    def nlp(self, target, q0=None, R_d=None, w_orientation: float = 0.0) -> Feasible:
        """The NLP alone, without the analytic shortcut: a solve from ``q0`` (clipped into the
        limits) if given, then from the spread starts in turn until one ends within ``tol``;
        the best kept. With ``q0`` given this is the answer before issue 11."""
        target = np.asarray(target, dtype=float)
        pvec = self._pvec(target, R_d, w_orientation)
        first = [] if q0 is None else [np.clip(np.asarray(q0, dtype=float), self.lbx, self.ubx)]
        best, iters, solves = None, 0, 0
        for x0 in first + self.starts:
            q, it = self._solve(x0, pvec)
            solves += 1
            iters = None if it is None or iters is None else iters + it
            f = self._answer(target, q, solves, iters)
            if best is None or f.distance < best.distance - 1e-12:
                best = f
            if best.reachable:
                break
        best.solves, best.iterations = solves, iters
        return best

    def __call__(self, target, q0, R_d=None, w_orientation: float = 0.0) -> Feasible:
        """The nearest reachable point to ``target`` (vehicle frame), from the joints ``q0``
        (the present ones: of several exact solutions, the one nearest to them)."""
        target = np.asarray(target, dtype=float)
        q0 = np.clip(np.asarray(q0, dtype=float), self.lbx, self.ubx)
        sol = nearest(ik_position(self.p, target), q0)
        if w_orientation == 0.0:
            if sol is not None:
                f = self._answer(target, np.array([*sol, q0[3]]), 0, 0)
                if f.reachable:
                    return f
            return self.nlp(target, None)
        if sol is not None:
            x_d = (np.eye(3) if R_d is None else np.asarray(R_d, dtype=float))[:, 0]
            q0 = np.array([*sol, wrist_roll(self.p, sol, x_d, q0[3], 2 * math.pi)])
        return self.nlp(target, q0, R_d, w_orientation)
