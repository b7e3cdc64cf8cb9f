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
  world, R_WB R_BC R_CP. The first accepted sighting adds the landmark with its full covariance,
  the cross-covariance with the vehicle included (P_lv = G P_vv; DESIGN 4.4: COLA2 leaves it
  out).

Every update is gated by its Mahalanobis distance (the chi-square quantile of ``gate``); each
returns its NIS, or None when gated out.
"""
from __future__ import annotations

import math

import numpy as np

from .gnc import euler_zyx

# chi-square quantiles at 0.999 for 1, 3 and 6 degrees of freedom
CHI2_999 = {1: 10.828, 3: 16.266, 6: 22.458}


def skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _euler_jacobian_of_rotation(angles) -> np.ndarray:
    """d(ZYX angles)/d(small rotation in the world frame), (3, 3): angles' rates from the
    world-frame angular velocity, T^-1 of Fossen with the world-frame form."""
    phi, theta, psi = angles
    c, s = math.cos, math.sin
    # world-frame angular velocity w = E(angles) * angle rates, E for ZYX (intrinsic)
    E = np.array([[c(theta) * c(psi), -s(psi), 0.0],
                  [c(theta) * s(psi), c(psi), 0.0],
                  [-s(theta), 0.0, 1.0]])
    return np.linalg.inv(E)


class EKFSLAM:
    """The filter. ``P0`` the initial covariance of [p, v] (DESIGN 4.4's diag(2, 2, 0.5,
    0.02, 0.02, 0.02)), ``q`` the acceleration noise (m^2/s^3), ``T_BC`` the camera's mount."""

    def __init__(self, p0, v0, P0_diag, q: float, T_BC, gate: float = 0.999):
        self.x = np.concatenate([np.asarray(p0, float), np.asarray(v0, float)])
        self.P = np.diag(np.asarray(P0_diag, float))
        self.q = float(q)
        self.T_BC = np.asarray(T_BC, float)
        self.gate = gate

    @property
    def has_landmark(self) -> bool:
        return len(self.x) == 12

    # ------------------------------------------------------------------ predict
    def predict(self, dt: float):
        n = len(self.x)
        F = np.eye(n)
        F[0:3, 3:6] = dt * np.eye(3)
        self.x = F @ self.x
        Q = np.zeros((n, n))
        q = self.q
        Q[0:3, 0:3] = q * dt ** 3 / 3 * np.eye(3)
        Q[0:3, 3:6] = Q[3:6, 0:3] = q * dt ** 2 / 2 * np.eye(3)
        Q[3:6, 3:6] = q * dt * np.eye(3)
        self.P = F @ self.P @ F.T + Q

    # ------------------------------------------------------------------ updates
    def _update(self, nu, H, R, dof: int) -> float | None:
        S = H @ self.P @ H.T + R
        Si = np.linalg.inv(S)
        nis = float(nu @ Si @ nu)
        if nis > CHI2_999[dof]:
            return None
        K = self.P @ H.T @ Si
        self.x = self.x + K @ nu
        IKH = np.eye(len(self.x)) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T  # Joseph form: stays symmetric PSD
        self.P = 0.5 * (self.P + self.P.T)
        return nis

    def update_dvl(self, z, sigma: float, R_WB, sigma_att: float = 0.0) -> float | None:
        n = len(self.x)
        v = self.x[3:6]
        H = np.zeros((3, n))
        H[:, 3:6] = R_WB.T
        J = skew(R_WB.T @ v)
        R = sigma ** 2 * np.eye(3) + sigma_att ** 2 * J @ J.T
        return self._update(np.asarray(z, float) - R_WB.T @ v, H, R, 3)

    def update_depth(self, z: float, sigma: float) -> float | None:
        H = np.zeros((1, len(self.x)))
        H[0, 2] = 1.0
        return self._update(np.array([z - self.x[2]]), H, np.array([[sigma ** 2]]), 1)

    def _camera_model(self, R_WB):
        """(R_CW, the camera's position in the world)."""
        R_WC = R_WB @ self.T_BC[:3, :3]
        return R_WC.T, self.x[0:3] + R_WB @ self.T_BC[:3, 3]

    def update_camera(self, T_CP, cov6, R_WB, sigma_att: float = 0.0) -> float | None:
        """The panel's pose in the camera frame with its covariance (translation, rotation
        vector in the camera frame). Adds the landmark on the first sighting (returns 0.0)."""
        T_CP = np.asarray(T_CP, float)
        cov6 = np.asarray(cov6, float)
        R_CW, c_W = self._camera_model(R_WB)
        R_WC = R_CW.T
        R_WP = R_WC @ T_CP[:3, :3]
        angles = np.array(euler_zyx(R_WP))
        Je = _euler_jacobian_of_rotation(angles)
        # the measurement's noise: the detection's, plus the attitude's, carried through the
        # model (an attitude error dth in the world moves z_p by R_CW [l - p]x dth)
        d = R_WC @ T_CP[:3, 3] + R_WB @ self.T_BC[:3, 3]       # l - p
        J = R_CW @ skew(d)
        R_pos_C = cov6[:3, :3] + sigma_att ** 2 * J @ J.T
        R_ang = Je @ (R_WC @ cov6[3:, 3:] @ R_WC.T + sigma_att ** 2 * np.eye(3)) @ Je.T
        if not self.has_landmark:
            self._add_landmark(c_W + R_WC @ T_CP[:3, 3], angles, R_WC, R_pos_C, R_ang)
            return 0.0
        n = len(self.x)
        H = np.zeros((6, n))
        H[0:3, 0:3] = -R_CW
        H[0:3, 6:9] = R_CW
        H[3:6, 9:12] = np.eye(3)
        nu = np.concatenate([T_CP[:3, 3] - R_CW @ (self.x[6:9] - c_W),
                             _wrap(angles - self.x[9:12])])
        R = np.zeros((6, 6))
        R[:3, :3] = R_pos_C
        R[3:, 3:] = R_ang
        return self._update(nu, H, R, 6)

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
