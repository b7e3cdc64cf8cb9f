"""EKF-SLAM of the vehicle and the panel landmark (paper III-B; DESIGN 4.4). Plain numpy.

State: x = [p (3), v (3)] the vehicle's position and velocity in the world (NED), then, once the
panel has been seen, [l (3), a (3)]: the panel frame's position in the world and its ZYX angles.
The vehicle's orientation is not a state: the IMU gives it (as the paper says), and its noise is
carried into the measurement noise of every update that uses it.

- predict(dt): constant velocity, white acceleration noise of spectral density ``q`` per axis
  (Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis); the landmark is still.
- DVL: z = R_WB^T v + noise (body velocity); the IMU's attitude noise adds J S_att J^T with
  J = [R_WB^T v]x.
- depth: z = p_z + noise.
- camera: the panel's pose in the camera frame, T_CP, with its covariance (translation, rotation
  vector): position z = R_CW (l - p - R_WB t_BC); orientation as the panel's ZYX angles in the
  world, R_WB R_BC R_CP. The landmark is added after ``confirm`` consecutive sightings agree
  (each one's landmark within the 6-dof gate of the one before; DESIGN 4.4, after COLA2: 4), so
  that one wrong detection at long range cannot seed it; it comes with its full covariance, the
  cross-covariance with the vehicle included (P_lv = G P_vv; DESIGN 4.4: COLA2 leaves it out).

Every update is gated by its Mahalanobis distance (the chi-square quantile of ``gate``); each
returns its NIS, or None when gated out. A gate can lock a filter out: once the velocity is
off by more than the gate admits (a hard acceleration the constant-velocity model did not
expect, a push), every later DVL ping is refused and the estimate runs away. Two defences:

- a manoeuvre (after Bar-Shalom's manoeuvre detection): a DVL ping the gate refuses is tried
  again with the velocity's covariance grown as if the acceleration noise since the last ping
  had been ``manoeuvre`` (10, then 100) times ``q``; only a ping refused even then is
  refused, and ``dvl_manoeuvres`` counts the accepted ones. The constant-velocity model can
  then keep a small ``q`` (consistent NIS in gentle motion) and still follow an autopilot's
  hard accelerations;
- after ``dvl_lockout`` consecutive refused pings the velocity is re-initialised from the
  DVL (its covariance the ping's, its correlations dropped) and ``dvl_resets`` counts it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from .gnc import euler_zyx

# chi-square quantiles at 0.999 for 1, 3 and 6 degrees of freedom
CHI2_999 = {1: 10.828, 3: 16.266, 6: 22.458}
MANOEUVRE = (10.0, 100.0)  # the acceleration noise a refused DVL ping is tried again with, x q


def skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _euler_jacobian_of_rotation(angles) -> np.ndarray:
    """d(ZYX angles)/d(small rotation in the world frame), (3, 3): angles' rates from the
    world-frame angular velocity, T^-1 of Fossen with the world-frame form."""
    phi, theta, psi = angles
    # the world-frame angular velocity is w = E (angle rates), E = [[c0 cp, -sp, 0],
    # [c0 sp, cp, 0], [-s0, 0, 1]] for ZYX (0: theta, p: psi); its inverse in closed form
    cp, sp, c0, t0 = math.cos(psi), math.sin(psi), math.cos(theta), math.tan(theta)
    return np.array([[cp / c0, sp / c0, 0.0], [-sp, cp, 0.0], [t0 * cp, t0 * sp, 1.0]])


class EKFSLAM:
    """The filter. ``P0`` the initial covariance of [p, v] (DESIGN 4.4's diag(2, 2, 0.5,
    0.02, 0.02, 0.02)), ``q`` the acceleration noise (m^2/s^3), ``T_BC`` the camera's mount."""

    def __init__(self, p0, v0, P0_diag, q: float, T_BC, gate: float = 0.999,
                 confirm: int = 4, dvl_lockout: int = 3):
        self.x = np.concatenate([np.asarray(p0, float), np.asarray(v0, float)])
        self.P = np.diag(np.asarray(P0_diag, float))
        self.q = float(q)
        self.T_BC = np.asarray(T_BC, float)
        self.R_BC, self.t_BC = self.T_BC[:3, :3].copy(), self.T_BC[:3, 3].copy()
        self.t_BC_in_C = self.R_BC.T @ self.t_BC  # the vehicle's origin to the camera, in C
        self.gate = gate
        self.confirm, self.dvl_lockout = int(confirm), int(dvl_lockout)
        self.candidate = None   # the last unconfirmed sighting: (l, a, its covariance, count)
        self.dvl_refused = 0
        self.dvl_resets = 0
        self.dvl_manoeuvres = 0
        self.since_dvl = 0.0   # s: prediction time since the last DVL update
        self._Q = (None, None)
        self._H_camera = np.zeros((6, 12))
        self._H_camera[3:6, 9:12] = np.eye(3)
        self._R_camera, self._nu_camera = np.zeros((6, 6)), np.zeros(6)  # buffers

    @property
    def has_landmark(self) -> bool:
        return len(self.x) == 12

    # ------------------------------------------------------------------ predict
    def predict(self, dt: float):
        """x <- F x, P <- F P F^T + Q with F = I + dt [[0, I], [0, 0]] on (p, v): done by
        its blocks (rows, then columns, of p gain dt times those of v)."""
        x, P, q = self.x, self.P, self.q
        x[0:3] += dt * x[3:6]
        P[0:3, :] += dt * P[3:6, :]
        P[:, 0:3] += dt * P[:, 3:6]
        if self._Q[0] != dt:  # Q of (p, v) for this dt, kept while dt stays the same
            I3 = np.eye(3)
            self._Q = (dt, np.block([[q * dt ** 3 / 3 * I3, q * dt ** 2 / 2 * I3],
                                     [q * dt ** 2 / 2 * I3, q * dt * I3]]))
        P[0:6, 0:6] += self._Q[1]
        self.since_dvl += dt

    def predict_with_delta_velocity(self, dt: float, dv, dv_cov):
        """The prediction driven by the IMU's delta-velocity ``dv`` over the step (world
        frame; what an IMU's accelerometers integrate, gravity removed) with its covariance
        ``dv_cov`` (3, 3): v <- v + dv, p <- p + dt v + dt dv / 2; the only process noise is
        the delta-velocity's (``q`` is not used)."""
        x, P = self.x, self.P
        dv = np.asarray(dv, float)
        x[0:3] += dt * x[3:6] + 0.5 * dt * dv
        x[3:6] += dv
        P[0:3, :] += dt * P[3:6, :]
        P[:, 0:3] += dt * P[:, 3:6]
        # the noise enters through G = [dt/2 I; I]: G C G^T
        P[0:3, 0:3] += 0.25 * dt * dt * dv_cov
        P[0:3, 3:6] += 0.5 * dt * dv_cov
        P[3:6, 0:3] += 0.5 * dt * dv_cov
        P[3:6, 3:6] += dv_cov
        self.since_dvl += dt

    # ------------------------------------------------------------------ updates
    def _update(self, nu, H, R, dof: int) -> float | None:
        PHt = self.P @ H.T
        S = H @ PHt + R
        c, info = dpotrf(S)  # Cholesky: S is symmetric positive definite
        if info != 0:
            return None
        nis = float(nu @ dpotrs(c, nu)[0])
        if nis > CHI2_999[dof]:
            return None
        K = dpotrs(c, PHt.T)[0].T  # P H^T S^-1
        self.x += K @ nu
        # Joseph form, (I - KH) P (I - KH)^T + K R K^T, multiplied out: P - K (PH^T)^T
        # - (PH^T) K^T + K S K^T (valid for any gain; stays symmetric PSD)
        KPHt = K @ PHt.T
        P = self.P - KPHt
        P -= KPHt.T
        P += K @ (S @ K.T)
        P += P.T
        P *= 0.5
        self.P = P
        return nis

    def update_dvl(self, z, sigma: float, R_WB, sigma_att: float = 0.0) -> float | None:
        n = len(self.x)
        v = self.x[3:6]
        H = np.zeros((3, n))
        H[:, 3:6] = R_WB.T
        J = skew(R_WB.T @ v)
        R = sigma ** 2 * np.eye(3) + sigma_att ** 2 * J @ J.T
        z = np.asarray(z, float)
        nis = self._update(z - R_WB.T @ v, H, R, 3)
        for factor in MANOEUVRE:  # refused: a manoeuvre the model did not expect?
            if nis is not None:
                break
            grow = (factor - 1.0) * self.q * self.since_dvl
            P = self.P.copy()
            self.P[3:6, 3:6] += grow * np.eye(3)
            self.P[0:3, 0:3] += grow * self.since_dvl ** 2 / 3 * np.eye(3)
            self.P[0:3, 3:6] += grow * self.since_dvl / 2 * np.eye(3)
            self.P[3:6, 0:3] += grow * self.since_dvl / 2 * np.eye(3)
            nis = self._update(z - R_WB.T @ self.x[3:6], H, R, 3)
            if nis is None:
                self.P = P
            else:
                self.dvl_manoeuvres += 1
        self.since_dvl = 0.0
        self.dvl_refused = 0 if nis is not None else self.dvl_refused + 1
        if self.dvl_refused >= self.dvl_lockout:  # locked out: start the velocity afresh
            self.x[3:6] = R_WB @ z
            self.P[3:6, :] = 0.0
            self.P[:, 3:6] = 0.0
            self.P[3:6, 3:6] = R_WB @ R @ R_WB.T
            self.dvl_refused = 0
            self.dvl_resets += 1
        return nis

    def update_depth(self, z: float, sigma: float) -> float | None:
        H = np.zeros((1, len(self.x)))
        H[0, 2] = 1.0
        return self._update(np.array([z - self.x[2]]), H, np.array([[sigma ** 2]]), 1)

    def update_camera(self, T_CP, cov6, R_WB, sigma_att: float = 0.0) -> float | None:
        """The panel's pose in the camera frame with its covariance (translation, rotation
        vector in the camera frame). Adds the landmark on the first sighting (returns 0.0)."""
        T_CP = np.asarray(T_CP, float)
        cov6 = np.asarray(cov6, float)
        R_WC = R_WB @ self.R_BC
        R_CW = R_WC.T
        t_W = R_WB @ self.t_BC                           # the camera from the vehicle, world
        c_W = self.x[0:3] + t_W
        angles = np.array(euler_zyx(R_WC @ T_CP[:3, :3]))
        Je = _euler_jacobian_of_rotation(angles)
        # the measurement's noise: the detection's, plus the attitude's, carried through the
        # model (an attitude error dth in the world moves z_p by R_CW [l - p]x dth)
        z_W = R_WC @ T_CP[:3, 3]
        # J J^T for J = R_CW [d]x, d = l - p: |d|^2 I - e e^T with e = R_CW d = t_CP + R_CB t_BC
        e = T_CP[:3, 3] + self.t_BC_in_C
        s2 = sigma_att ** 2
        R = self._R_camera  # its off-diagonal blocks stay 0
        R[:3, :3] = cov6[:3, :3] - s2 * (e[:, None] * e[None, :])
        R.flat[0:19:7] += s2 * float(e @ e)
        A = R_WC @ cov6[3:, 3:] @ R_CW
        A.flat[::4] += s2
        R[3:, 3:] = Je @ A @ Je.T
        if not self.has_landmark:
            l = c_W + z_W
            if self._confirmed(l, angles, R_WC @ R[:3, :3] @ R_CW, R[3:, 3:]):
                self._add_landmark(l, angles, R_WC, R[:3, :3], R[3:, 3:])
            return 0.0
        H = self._H_camera
        H[0:3, 0:3] = -R_CW
        H[0:3, 6:9] = R_CW
        nu = self._nu_camera
        nu[:3] = T_CP[:3, 3] - R_CW @ (self.x[6:9] - c_W)
        nu[3:] = _wrap(angles - self.x[9:12])
        return self._update(nu, H, R, 6)

    def _confirmed(self, l, a, C_pos, C_ang) -> bool:
        """Counts consecutive sightings whose landmarks agree (the 6-dof gate on their
        difference, both sightings' noise and the vehicle's uncertainty in between); True at
        ``confirm`` of them."""
        C = np.zeros((6, 6))
        C[:3, :3], C[3:, 3:] = C_pos, C_ang
        P_pp = self.P[:3, :3].copy()
        count = 1
        if self.candidate is not None:
            l0, a0, C0, P0, n0 = self.candidate
            d = np.concatenate([l - l0, _wrap(a - a0)])
            S = C + C0
            S[:3, :3] += np.diag(np.abs(np.diag(P_pp - P0)))  # the vehicle moved in between
            if float(d @ np.linalg.solve(S, d)) <= CHI2_999[6]:
                count = n0 + 1
        self.candidate = (l, a, C, P_pp, count)
        if count >= self.confirm:
            self.candidate = None
            return True
        return False

    def _add_landmark(self, l, a, R_WC, R_pos_C, R_ang):
        """l = p + R_WB t_BC + R_WC z_p: G = dl/dx (I on p), and the measurement's part."""
        n = len(self.x)
        G = np.zeros((6, n))
        G[0:3, 0:3] = np.eye(3)
        Pll = G @ self.P @ G.T
        Pll[:3, :3] += R_WC @ R_pos_C @ R_WC.T
        Pll[3:, 3:] += R_ang
        Plx = G @ self.P
        self.x = np.concatenate([self.x, l, a])
        P = np.zeros((n + 6, n + 6))
        P[:n, :n] = self.P
        P[n:, :n] = Plx
        P[:n, n:] = Plx.T
        P[n:, n:] = Pll
        self.P = P
