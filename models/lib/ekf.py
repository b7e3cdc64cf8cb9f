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
  refused, and ``dvl_manoeuvres`` counts the accepted ones (the manoeuvre lasts the time
  since the last ping, at most ``manoeuvre_window`` when it is set: issue 30's ``relock``). The constant-velocity model can
  then keep a small ``q`` (consistent NIS in gentle motion) and still follow an autopilot's
  hard accelerations;
- after ``dvl_lockout`` consecutive refused pings the velocity is re-initialised from the
  DVL (its covariance the ping's, its correlations dropped) and ``dvl_resets`` counts it.

Calibration in the filter (issue 30's ``calibration`` fix; all off: the paper's filter, bit for
bit). :class:`Augment` names the sensors' slow errors the state carries between [p, v] and the
landmark, each with its prior (the datasheet's or the calibration's own uncertainty, never the
error's value), each present only when its prior is above 0:

- ``b_a`` (3): the accelerometers' bias, body frame; the delta-velocity prediction takes it
  out: v <- v + R_WB (dv_B - b_a dt), a random walk of ``accel_walk``. Observable from the
  DVL's velocity (and the camera's positions) while the vehicle's attitude is known: the
  velocity's error grows as b_a t between pings;
- ``b_d`` (3): the DVL's bias, body frame: z = R_WB^T v + b_d. Observable only against a
  position reference: the landmark, static, seen by the camera while the DVL integrates the
  motion (the two disagree at the rate b_d);
- the camera's calibration (7): ``s`` the focal length's relative error (it scales the
  detection's depth, the camera's z), ``th`` (3) and ``dt`` (3) the rotation and offset of the
  true camera from the calibrated mount, in its frame (the principal point's error is a
  rotation of the rays, folded into ``th``): z = S dR^T (R_CW (l - c) - dt), the panel's
  angles rotated by -R_WC th. s is observable from the range's change against the DVL's
  motion; th and dt only partly (the landmark absorbs what the vehicle's motion does not tell
  apart): they stay near their priors and keep the vehicle-to-panel covariance honest (as
  consider states);
- the heading's drift (2): ``e`` the AHRS's heading error and ``b_g`` the z gyro's bias it
  integrates (e' = b_g, b_g a random walk of ``gyro_walk``): the attitude the filter uses is
  Rz(-e) R_WB of the AHRS's R_WB, in the prediction, the DVL's and the cameras' models and the
  landmark's first sighting. A heading error common to the vehicle and the map is not
  observable (it turns the whole map); its drift since the landmark was mapped is, from the
  landmark's bearing. The states keep the vehicle-to-panel covariance honest across the
  image, where a heading error e at range r is e r.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from .gnc import Rzyx, euler_zyx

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


class Augment:
    """The optional states of the filter (module docstring): each prior's standard deviation,
    0 for a state left out (all 0: the paper's filter). ``accel`` m/s^2, ``accel_walk``
    m/s^2/sqrt(s), ``dvl`` m/s, ``camera`` (focal 1, rotation rad, offset m), ``gyro`` rad/s
    and ``gyro_walk`` rad/s/sqrt(s) (the heading's drift: present when either is above 0)."""

    def __init__(self, accel: float = 0.0, accel_walk: float = 0.0, dvl: float = 0.0,
                 camera=(0.0, 0.0, 0.0), gyro: float = 0.0, gyro_walk: float = 0.0):
        self.accel, self.accel_walk, self.dvl = float(accel), float(accel_walk), float(dvl)
        self.camera = tuple(float(c) for c in camera)
        self.gyro, self.gyro_walk = float(gyro), float(gyro_walk)
        n = 6
        self.ba = slice(n, n + 3) if self.accel > 0 else None
        n += 3 if self.ba else 0
        self.bd = slice(n, n + 3) if self.dvl > 0 else None
        n += 3 if self.bd else 0
        self.cam = n if any(c > 0 for c in self.camera) else None  # s, th (3), dt (3)
        n += 7 if self.cam is not None else 0
        # e, b_g: the heading's error and the gyro's bias
        self.hd = n if self.gyro > 0 or self.gyro_walk > 0 else None
        n += 2 if self.hd is not None else 0
        self.n = n

    def prior(self) -> np.ndarray:
        """The augmented states' prior variances, in their order."""
        v = []
        if self.ba:
            v += [self.accel ** 2] * 3
        if self.bd:
            v += [self.dvl ** 2] * 3
        if self.cam is not None:
            s, th, d = self.camera
            v += [s ** 2] + [th ** 2] * 3 + [d ** 2] * 3
        if self.hd is not None:  # the heading starts aligned: its error is the bias's since
            v += [0.0, self.gyro ** 2]
        return np.array(v)


class EKFSLAM:
    """The filter. ``P0`` the initial covariance of [p, v] (DESIGN 4.4's diag(2, 2, 0.5,
    0.02, 0.02, 0.02)), ``q`` the acceleration noise (m^2/s^3), ``T_BC`` the camera's mount."""

    def __init__(self, p0, v0, P0_diag, q: float, T_BC, gate: float = 0.999,
                 confirm: int = 4, dvl_lockout: int = 3, augment: Augment | None = None):
        self.aug = augment or Augment()
        self.L = self.aug.n  # the landmark's first index, once it is in the state
        extra = self.aug.prior()
        self.x = np.concatenate([np.asarray(p0, float), np.asarray(v0, float),
                                 np.zeros(len(extra))])
        self.P = np.diag(np.concatenate([np.asarray(P0_diag, float), extra]))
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
        # s: the longest manoeuvre a refused ping is taken for (0: the time since the last
        # ping, however long; after a lost bottom lock that grew the position's variance by
        # tens of m^2 and let the first ping back pull the estimate off by decimetres)
        self.manoeuvre_window = 0.0
        self._Q = (None, None)
        self._H_camera = np.zeros((6, self.L + 6))
        self._H_camera[3:6, self.L + 3:self.L + 6] = np.eye(3)
        self._R_camera, self._nu_camera = np.zeros((6, 6)), np.zeros(6)  # buffers

    def attitude(self, R_WB) -> np.ndarray:
        """The attitude the models use: the AHRS's ``R_WB``, turned back by the heading's
        error where it is a state (Rz(-e) R_WB)."""
        h = self.aug.hd
        if h is None:
            return R_WB
        c, s = math.cos(self.x[h]), math.sin(self.x[h])
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_WB

    def _heading_predict(self, dt: float):
        """e <- e + dt b_g, b_g a random walk (the heading's states: after a prediction of
        the rest, whose rows and columns of e the F of this step leaves as they were)."""
        h = self.aug.hd
        if h is None:
            return
        P = self.P
        self.x[h] += dt * self.x[h + 1]
        P[h, :] += dt * P[h + 1, :]
        P[:, h] += dt * P[:, h + 1]
        P[h + 1, h + 1] += self.aug.gyro_walk ** 2 * dt

    @property
    def has_landmark(self) -> bool:
        return len(self.x) == self.L + 6

    @property
    def landmark(self) -> slice:
        """The landmark's position's indices in the state."""
        return slice(self.L, self.L + 3)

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
        self._heading_predict(dt)
        self.since_dvl += dt

    def predict_with_delta_velocity(self, dt: float, dv, dv_cov, R_WB=None):
        """The prediction driven by the IMU's delta-velocity ``dv`` over the step (world
        frame; what an IMU's accelerometers integrate, gravity removed) with its covariance
        ``dv_cov`` (3, 3): v <- v + dv, p <- p + dt v + dt dv / 2; the only process noise is
        the delta-velocity's (``q`` is not used). With the accelerometers' bias in the state,
        ``R_WB`` the IMU's attitude: dv less R_WB b_a dt (:meth:`_predict_with_bias`)."""
        x, P = self.x, self.P
        dv = np.asarray(dv, float)
        if self.aug.ba is not None or self.aug.hd is not None:
            self._predict_with_bias(dt, dv, dv_cov, R_WB)
            return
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

    def _predict_with_bias(self, dt: float, dv, dv_cov, R_WB):
        """The delta-velocity prediction with the accelerometers' bias b_a (body frame) in
        the state: v <- v + dv - R_WB b_a dt, p <- p + dt v + dt (dv - R_WB b_a dt) / 2, b_a a
        random walk; P <- F P F^T + G C G^T + the walk's, F by its blocks. With the heading's
        states (and without b_a) too: dv (the AHRS's attitude's) turned by Rz(-e), its
        Jacobian in e in F, then e <- e + dt b_g."""
        x, ba, h = self.x, self.aug.ba, self.aug.hd
        F = np.eye(len(x))
        if h is not None:  # dv was turned to the world by the AHRS's heading
            R_WB = None if R_WB is None else self.attitude(R_WB)
            dv = self.attitude(np.eye(3)) @ dv
        if ba is not None:
            Rb = np.asarray(R_WB, float) * dt  # d(dv)/d(-b_a)
            dvc = dv - Rb @ x[ba]
            F[0:3, ba] = -0.5 * dt * Rb
            F[3:6, ba] = -Rb
        else:
            dvc = dv
        if h is not None:  # d(Rz(-e) dv)/de = -[e_z]x Rz(-e) dv
            J = -np.array([-dvc[1], dvc[0], 0.0])
            F[3:6, h] = J
            F[0:3, h] = 0.5 * dt * J
        x[0:3] += dt * x[3:6] + 0.5 * dt * dvc
        x[3:6] += dvc
        F[0:3, 3:6] = dt * np.eye(3)
        P = F @ self.P @ F.T
        P[0:3, 0:3] += 0.25 * dt * dt * dv_cov
        P[0:3, 3:6] += 0.5 * dt * dv_cov
        P[3:6, 0:3] += 0.5 * dt * dv_cov
        P[3:6, 3:6] += dv_cov
        if ba is not None:
            P[ba, ba] += self.aug.accel_walk ** 2 * dt * np.eye(3)
        self.P = P
        self._heading_predict(dt)
        self.since_dvl += dt

    # ------------------------------------------------------------------ updates
    def _update(self, nu, H, R, dof: int) -> float | None:
        # scipy.linalg takes 100 ms and more to import: paid where a filter first updates, not
        # by every process that imports this module (every valvesim command, through the
        # vision unit's eye-in-hand camera)
        from scipy.linalg.lapack import dpotrf, dpotrs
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
        R_WB = self.attitude(R_WB)
        H[:, 3:6] = R_WB.T
        h = self.aug.hd
        if h is not None:  # d(R_WB^T v)/de = R_WB^T [e_z]x v
            H[:, h] = R_WB.T @ np.array([-v[1], v[0], 0.0])
        J = skew(R_WB.T @ v)
        R = sigma ** 2 * np.eye(3) + sigma_att ** 2 * J @ J.T
        z = np.asarray(z, float)
        bd = self.aug.bd
        if bd is not None:  # the DVL's bias: z = R_WB^T v + b_d
            H[:, bd] = np.eye(3)
            z = z - self.x[bd]
        nis = self._update(z - R_WB.T @ v, H, R, 3)
        for factor in MANOEUVRE:  # refused: a manoeuvre the model did not expect?
            if nis is not None:
                break
            T = self.since_dvl if self.manoeuvre_window <= 0 else \
                min(self.since_dvl, self.manoeuvre_window)
            grow = (factor - 1.0) * self.q * T
            P = self.P.copy()
            self.P[3:6, 3:6] += grow * np.eye(3)
            self.P[0:3, 0:3] += grow * T ** 2 / 3 * np.eye(3)
            self.P[0:3, 3:6] += grow * T / 2 * np.eye(3)
            self.P[3:6, 0:3] += grow * T / 2 * np.eye(3)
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

    def update_camera(self, T_CP, cov6, R_WB, sigma_att: float = 0.0,
                      shift=None) -> float | None:
        """The panel's pose in the camera frame with its covariance (translation, rotation
        vector in the camera frame). Adds the landmark on the first sighting (returns 0.0).
        A detection fused late: ``R_WB`` the attitude when its image was taken, ``shift``
        the vehicle's displacement since then (world frame, the filter's own dead reckoning
        over the latency): the camera was at p - shift."""
        T_CP = np.asarray(T_CP, float)
        cov6 = np.asarray(cov6, float)
        R_BC, t_BC, t_BC_in_C, c = self.R_BC, self.t_BC, self.t_BC_in_C, self.aug.cam
        R_WB = self.attitude(R_WB)
        R_WC = R_WB @ R_BC
        R_CW = R_WC.T
        t_W = R_WB @ t_BC                                # the camera from the vehicle, world
        c_W = self.x[0:3] + t_W
        if shift is not None:
            c_W = c_W - shift
        angles = np.array(euler_zyx(R_WC @ T_CP[:3, :3]))
        Je = _euler_jacobian_of_rotation(angles)
        # the measurement's noise: the detection's, plus the attitude's, carried through the
        # model (an attitude error dth in the world moves z_p by R_CW [l - p]x dth)
        z_W = R_WC @ T_CP[:3, 3]
        # J J^T for J = R_CW [d]x, d = l - p: |d|^2 I - e e^T with e = R_CW d = t_CP + R_CB t_BC
        e = T_CP[:3, 3] + t_BC_in_C
        s2 = sigma_att ** 2
        R = self._R_camera  # its off-diagonal blocks stay 0
        R[:3, :3] = cov6[:3, :3] - s2 * (e[:, None] * e[None, :])
        R.flat[0:19:7] += s2 * float(e @ e)
        A = R_WC @ cov6[3:, 3:] @ R_CW
        A.flat[::4] += s2
        R[3:, 3:] = Je @ A @ Je.T
        h = self.aug.hd
        if not self.has_landmark:
            G = None
            if c is not None:  # the calibration's estimate undone, its Jacobian kept
                z_W, G = self._calibrated_sighting(T_CP[:3, 3], R_WC, Je)
            l = c_W + z_W
            if self._confirmed(l, angles, R_WC @ R[:3, :3] @ R_CW, R[3:, 3:]):
                G_h = None
                if h is not None:  # dl/de = -[e_z]x (l - p + shift), da/de = -Je e_z
                    w = l - c_W + t_W
                    G_h = np.concatenate([[w[1], -w[0], 0.0], -Je[:, 2]])
                self._add_landmark(l, angles, R_WC, R[:3, :3], R[3:, 3:], G, G_h)
            return 0.0
        H = self._H_camera
        L = self.L
        nu = self._nu_camera
        if c is None:
            H[0:3, 0:3] = -R_CW
            H[0:3, L:L + 3] = R_CW
            nu[:3] = T_CP[:3, 3] - R_CW @ (self.x[L:L + 3] - c_W)
            nu[3:] = _wrap(angles - self.x[L + 3:L + 6])
        else:
            self._calibrated_model(H, nu, T_CP[:3, 3], angles, R_CW, c_W, Je)
        if h is not None:  # dh/de: the position's through R_CW, the angles' Je e_z
            w = self.x[L:L + 3] - c_W + t_W
            ew = np.array([-w[1], w[0], 0.0])
            H[0:3, h] = (-H[0:3, 0:3]) @ ew  # -H_p is R_CW, or S dR^T R_CW calibrated
            H[3:6, h] = Je[:, 2]
        return self._update(nu, H, R, 6)

    def update_point(self, z, cov3, R_WB, mount, point, sigma_att: float = 0.0,
                     shift=None) -> float | None:
        """A point of the landmark (``point``, in the panel's frame: a valve's centre) seen at
        ``z`` (3,) in the frame of a camera at ``mount`` (4, 4) in the vehicle frame (the
        eye-in-hand camera's, at the arm's pose of its image), ``cov3`` its covariance:
        z = R_CW (l + R_WP(a) c - p - R_WB t_BC). A point near what the camera sees best, not
        the panel's centre and angles, which a close view of a patch of the face gives 10 to
        40 mrad off. None before a landmark, or gated out."""
        if not self.has_landmark:
            return None
        L = self.L
        R_BC, t_BC = mount[:3, :3], mount[:3, 3]
        R_WB = self.attitude(R_WB)
        R_CW = (R_WB @ R_BC).T
        c_W = self.x[0:3] + R_WB @ t_BC
        if shift is not None:
            c_W = c_W - shift
        a = self.x[L + 3:L + 6]
        r = Rzyx(*a) @ np.asarray(point, float)
        H = np.zeros((3, len(self.x)))
        H[:, 0:3] = -R_CW
        H[:, L:L + 3] = R_CW
        # d(R_WP c)/da = -[R_WP c]x E(a), E the world angular velocity of the angles' rates
        H[:, L + 3:L + 6] = -R_CW @ skew(r) @ np.linalg.inv(_euler_jacobian_of_rotation(a))
        if self.aug.hd is not None:  # R_CW [e_z]x (l + r - p + shift)
            w = self.x[L:L + 3] + r - c_W + R_WB @ t_BC
            H[:, self.aug.hd] = R_CW @ np.array([-w[1], w[0], 0.0])
        zc = np.asarray(z, float)
        Rn = np.asarray(cov3, float) + sigma_att ** 2 * (float(zc @ zc) * np.eye(3)
                                                          - np.outer(zc, zc))
        return self._update(zc - R_CW @ (self.x[L:L + 3] + r - c_W), H, Rn, 3)

    def _calibration(self):
        """The camera's calibration states: s, dR (rotation matrix of th), dt."""
        c = self.aug.cam
        s, th, d = self.x[c], self.x[c + 1:c + 4], self.x[c + 4:c + 7]
        return float(s), cv2.Rodrigues(np.asarray(th, float))[0], d

    def _calibrated_model(self, H, nu, z, angles, R_CW, c_W, Je):
        """The camera's model with its calibration states (module docstring): fills the
        Jacobian H (6, n) and the innovation nu."""
        c, L = self.aug.cam, self.L
        s, dR, d = self._calibration()
        y = R_CW @ (self.x[L:L + 3] - c_W)
        u = dR.T @ (y - d)
        S = np.diag([1.0, 1.0, 1.0 + s])
        A = S @ dR.T @ R_CW
        H[0:3, 0:3] = -A
        H[0:3, L:L + 3] = A
        H[0:3, c] = [0.0, 0.0, u[2]]
        H[0:3, c + 1:c + 4] = S @ skew(u)
        H[0:3, c + 4:c + 7] = -S @ dR.T
        B = Je @ R_CW.T
        H[3:6, c + 1:c + 4] = -B
        nu[:3] = z - S @ u
        nu[3:] = _wrap(angles - self.x[L + 3:L + 6] + B @ self.x[c + 1:c + 4])

    def _calibrated_sighting(self, z, R_WC, Je):
        """A first sighting through the calibration's estimate: the landmark's offset from the
        camera in the world, and the Jacobian (6, 7) of the landmark (position, angles) in
        the calibration's states."""
        s, dR, d = self._calibration()
        u = np.array([z[0], z[1], z[2] / (1.0 + s)])
        y = dR @ u + d
        G = np.zeros((6, 7))
        G[0:3, 0] = -R_WC @ dR @ np.array([0.0, 0.0, u[2] / (1.0 + s)])
        G[0:3, 1:4] = -R_WC @ skew(dR @ u)
        G[0:3, 4:7] = R_WC
        G[3:6, 1:4] = Je @ R_WC
        return R_WC @ y, G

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

    def _add_landmark(self, l, a, R_WC, R_pos_C, R_ang, G_cal=None, G_head=None):
        """l = p + R_WB t_BC + R_WC z_p: G = dl/dx (I on p; ``G_cal`` on the camera's
        calibration states, ``G_head`` (6,) on the heading's error), and the measurement's
        part."""
        n = len(self.x)
        G = np.zeros((6, n))
        G[0:3, 0:3] = np.eye(3)
        if G_cal is not None:
            c = self.aug.cam
            G[:, c:c + 7] = G_cal
        if G_head is not None:
            G[:, self.aug.hd] = G_head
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
