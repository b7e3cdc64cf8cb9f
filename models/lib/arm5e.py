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
same code runs on floats and on CasADi symbols (the NLP of :class:`Feasibility`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import params as _params
from .gnc import Rzyx, euler_zyx

URDF = "uji-ros-pkg/underwater_simulation uwsim/data/scenes/g500ARM5.urdf (DH model, 2014)"


_p = _params.sourced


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
                         "for a slower arm)")
    servo_time_constant: float = _p(0.1, "s", "first-order response of each joint servo",
                                    "chosen")
    jaw_min: float = _p(-0.05816, "rad", "jaw opening, closed", URDF)
    jaw_max: float = _p(1.337696, "rad", "jaw opening, fully open", URDF)
    jaw_stroke_time: float = _p(2.0, "s", "time for the full jaw stroke", "chosen (DESIGN 4.2)")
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


def fk(p: ARM5E, q) -> np.ndarray:
    """X_BE: the end-effector (grasp point) frame in the vehicle frame, (4, 4)."""
    return np.array(chain(p, [float(x) for x in q])[-1], dtype=float)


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
               period: float = math.pi) -> float:
    """The roll that turns the gripper's x axis nearest to ``x_axis_d`` (vehicle frame) about
    the roll axis: of its equivalents modulo ``period`` within the limits, the one nearest to
    the present roll ``q4_now``. The default period, pi, is the two-jaw gripper's symmetry (a
    half turn gives the same grasp): from the middle of its range the wrist turns a quarter turn
    at most to match an orientation; 2 pi tells the jaws apart."""
    T3 = chain(p, [q123[0], q123[1], q123[2], 0.0])[2]
    x3 = np.array([T3[r][0] for r in range(3)])
    y3 = np.array([T3[r][1] for r in range(3)])
    xd = np.asarray(x_axis_d, dtype=float)
    q4 = math.atan2(float(xd @ y3), float(xd @ x3))
    lo, hi = p.q_min[3], p.q_max[3]
    k0 = math.floor((lo - q4) / period)
    options = [q4 + k * period for k in range(k0, k0 + int(math.ceil((hi - lo) / period)) + 2)]
    options = [a for a in options if lo <= a <= hi]
    if not options:
        return min(max(q4, lo), hi)
    return min(options, key=lambda a: abs(a - q4_now))


def nearest(solutions, q) -> tuple | None:
    """The solution nearest to the joints q (first three), or None."""
    if not solutions:
        return None
    return min(solutions, key=lambda s: sum((a - b) ** 2 for a, b in zip(s, q)))


# ------------------------------------------------------------------------ CasADi feasibility
@dataclass
class Feasible:
    """The answer of :class:`Feasibility`: whether the target is reachable, the nearest
    reachable joints, and the residual target - FK(q) (vehicle frame, m)."""

    reachable: bool
    q: np.ndarray
    residual: np.ndarray
    distance: float
    iterations: int


class Feasibility:
    """min over q within the limits of |FK_pos(q) - p|^2 + w |R(q) - R_d|_F^2, by CasADi's SQP
    (``sqpmethod`` with its ``qrqp`` QP solver), built once and reused with warm starts.

    A solve starts from the joints given (warm start); if it ends farther than ``tol`` from the
    target it is repeated from a few spread starts and the best is kept, so a local minimum of
    the folded arm does not pass for unreachability.
    """

    def __init__(self, p: ARM5E, tol: float = 1e-6):
        import casadi as ca
        self.p = p
        self.tol = tol
        q = ca.SX.sym("q", 4)
        target = ca.SX.sym("target", 3)
        R_d = ca.SX.sym("R_d", 9)         # row-major
        w = ca.SX.sym("w")
        T = chain(p, [q[i] for i in range(4)], ca.cos, ca.sin)[-1]
        pos = ca.vertcat(T[0][3], T[1][3], T[2][3])
        R = ca.vertcat(*[T[i][j] for i in range(3) for j in range(3)])
        f = ca.sumsqr(pos - target) + w * ca.sumsqr(R - R_d)
        opts = {"qpsol": "qrqp", "hessian_approximation": "exact",
                "convexify_strategy": "eigen-clip", "max_iter": 100, "tol_pr": 1e-14,
                "tol_du": 1e-14, "min_step_size": 1e-16, "print_time": False,
                "print_iteration": False, "print_header": False, "print_status": False,
                "error_on_fail": False,
                "qpsol_options": {"print_iter": False, "print_header": False,
                                  "error_on_fail": False}}
        self.solver = ca.nlpsol("arm5e_feasibility", "sqpmethod",
                                {"x": q, "p": ca.vertcat(target, R_d, w), "f": f}, opts)
        self.fk_pos = ca.Function("fk_pos", [q], [pos])
        self.lbx = np.array(p.q_min)
        self.ubx = np.array(p.q_max)
        mid = 0.5 * (self.lbx + self.ubx)
        span = self.ubx - self.lbx
        self.starts = [mid] + [mid + 0.35 * span * np.array(s) for s in
                               ((1, 1, 1, 0), (-1, 1, -1, 0), (1, -1, -1, 0), (-1, -1, 1, 0))]

    def _solve(self, x0, pvec):
        r = self.solver(x0=x0, p=pvec, lbx=self.lbx, ubx=self.ubx)
        q = np.array(r["x"], dtype=float).ravel()
        return q, int(self.solver.stats().get("iter_count", 0))

    def __call__(self, target, q0, R_d=None, w_orientation: float = 0.0) -> Feasible:
        target = np.asarray(target, dtype=float)
        Rd = np.eye(3) if R_d is None else np.asarray(R_d, dtype=float)
        pvec = np.concatenate([target, Rd.ravel(), [w_orientation]])
        x0 = np.clip(np.asarray(q0, dtype=float), self.lbx, self.ubx)
        q, iters = self._solve(x0, pvec)
        res = target - np.array(self.fk_pos(q), dtype=float).ravel()
        if np.linalg.norm(res) > self.tol:
            for s in self.starts:
                qs, it = self._solve(s, pvec)
                iters += it
                rs = target - np.array(self.fk_pos(qs), dtype=float).ravel()
                if np.linalg.norm(rs) < np.linalg.norm(res) - 1e-12:
                    q, res = qs, rs
                if np.linalg.norm(res) <= self.tol:
                    break
        d = float(np.linalg.norm(res))
        return Feasible(reachable=d <= self.tol, q=q, residual=res, distance=d,
                        iterations=iters)
