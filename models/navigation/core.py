"""Core of the navigation unit: the sensors on the true motion (IMU, DVL, depth) and the
EKF-SLAM (models.lib.ekf) fed by them and by the vision unit's detections."""
from __future__ import annotations

from collections import deque

import numpy as np

from ..lib.arm5e import pose_matrix
from ..lib.ekf import EKFSLAM, Augment
from ..lib.gnc import Rzyx, ssa
from ..lib.sensors import AHRS, DVL, Delay

GRAVITY = 9.81  # m/s^2
SENSOR_ERRORS = ("dvl_scale_sigma", "dvl_bias_sigma", "seabed_depth", "dvl_min_altitude",
                 "dvl_max_altitude", "dvl_dropout", "panel_wall", "dvl_position",
                 "dvl_beam_angle", "gyro_bias_sigma", "gyro_bias_walk", "accel_bias_sigma")


class NavigationCore:
    """Every step (the IMU's period): the IMU's attitude and rates (noise, a heading bias);
    every ``dvl_period`` the DVL's body velocity and the depth; whenever the vision unit's
    frame number changes with a detection, the camera update. The estimate starts drawn from
    the initial covariance around the truth (seeded)."""

    def __init__(self, params):
        g = lambda k: np.asarray(params[k], dtype=float)  # noqa: E731
        self.att_sigma, self.rate_sigma = g("attitude_sigma"), float(params["rate_sigma"])
        self.heading_bias = float(params["heading_bias"])
        self.dvl_sigma, self.depth_sigma = float(params["dvl_sigma"]), float(params["depth_sigma"])
        self.dvl_period = float(params["dvl_period"])
        self.q = float(params["acceleration_noise"])
        self.P0 = g("initial_sigma") ** 2
        self.cam_scale = float(params["camera_noise_scale"])
        self.cam_axes = g("camera_noise_axes")
        self.seed = int(params["seed"])
        self.confirm, self.dvl_lockout = int(params["confirm"]), int(params["dvl_lockout"])
        self.use_dv = bool(params["delta_velocity"])
        self.dv_sigma = float(params["delta_velocity_sigma"])
        # the realistic world's sensor errors (all 0: the ideal world, bit for bit)
        self.errors = {k: params[k] for k in SENSOR_ERRORS}
        self.depth_bias_sigma = float(params["depth_bias_sigma"])
        self.dvl_latency = float(params["dvl_latency"])
        self.cam_latency = float(params["camera_latency"])
        # issue 30's fixes (all off: the paper's filter, bit for bit)
        self.augment = Augment(float(params["accel_bias_prior"]),
                               float(params["accel_bias_walk"]),
                               float(params["dvl_bias_prior"]),
                               g("camera_calibration_prior"),
                               float(params["gyro_bias_prior"]),
                               float(params["gyro_walk_prior"]))
        self.delayed = bool(params["delayed_fusion"])
        # the eye-in-hand camera's calibration, into its points' covariance
        self.hand_var = float(params["hand_noise"]) ** 2
        self.manoeuvre_window = float(params["manoeuvre_window"])

    def reset(self, start, inputs):
        self.T_BC = pose_matrix(np.asarray(inputs["camera_mount"], float))  # the camera's
        self.rng = np.random.default_rng([44, self.seed])
        eta, nu = np.asarray(inputs["true_eta"], float), np.asarray(inputs["true_nu"], float)
        R = Rzyx(*eta[3:])
        p0 = eta[:3] + self.rng.normal(0.0, np.sqrt(self.P0[:3]))
        v0 = R @ nu[:3] + self.rng.normal(0.0, np.sqrt(self.P0[3:]))
        self.ekf = EKFSLAM(p0, v0, self.P0, self.q, self.T_BC, confirm=self.confirm,
                           dvl_lockout=self.dvl_lockout, augment=self.augment)
        self.ekf.manoeuvre_window = self.manoeuvre_window
        self.moved = np.zeros(3)  # the dead-reckoned displacement since the start (world)
        self.sped = np.zeros(3)   # the velocity's change by the predictions since the start
        self.history = deque()    # (t, moved, R_WB, sped) of the last steps, for late ones
        self.frame = None
        self.hand_frames, self.hand_accepted = 0, 0
        self.since_dvl = 0.0
        self.v_prev = R @ nu[:3]  # the true world velocity, for the IMU's delta-velocity
        self.nis = np.zeros(3)
        self.accepted = self.gated = 0
        self.t = self.last_accepted = 0.0  # the start: t = 0
        self.dvl = DVL(self.errors, np.random.default_rng([50, self.seed]))
        self.ahrs = AHRS(self.errors, np.random.default_rng([51, self.seed]))
        rb = np.random.default_rng([52, self.seed])
        self.depth_bias = rb.normal(0.0, self.depth_bias_sigma) if self.depth_bias_sigma else 0.0
        self.nu_seen = Delay(self.dvl_latency)
        self.dvl_lost, self.pending, self.camera_delay = 0, [], 0.0
        self._camera(inputs, Rzyx(*self._imu_attitude(inputs)))  # a detection at the start
        return self._outputs(inputs)

    def _camera(self, inputs, R_WB):
        self._R_now = R_WB
        self._camera_update(inputs, R_WB)

    def _camera_update(self, inputs, R_WB):
        """The camera update, once per new frame with a detection: at once, or held until the
        image processing's latency has passed since the image was taken (``stamp``), then
        fused as if it were taken now (the paper's filter)."""
        frame = int(inputs["frame"])
        if frame != self.frame:
            self.frame = frame
            if bool(inputs["detected"]):
                self._detection(inputs, R_WB, (
                    np.asarray(inputs["panel_in_camera"], float).copy(),
                    np.asarray(inputs["camera_covariance"], float).copy(), None))
        hand = int(inputs.get("hand_frames", 0))  # none without an eye-in-hand camera
        if hand != self.hand_frames:  # the eye-in-hand camera's new frame
            self.hand_frames = hand
            if bool(inputs["hand_detected"]):
                self._detection(inputs, R_WB, (
                    np.asarray(inputs["hand_point"], float).copy(),
                    np.asarray(inputs["hand_point_covariance"], float) + self.hand_var,
                    (pose_matrix(np.asarray(inputs["hand_mount"], float)),
                     np.asarray(inputs["hand_point_on_panel"], float).copy())))
        while self.pending and self.pending[0][0] + self.cam_latency <= self.t + 1e-9:
            stamp, d = self.pending.pop(0)
            self.camera_delay = self.t - stamp
            if self.delayed:
                self._fuse(d, *self._then(stamp))
            else:
                self._fuse(d, R_WB)

    def _detection(self, inputs, R_WB, d):
        """A detection (its pose, covariance, and mount: None for the front camera's) fused
        at once, or held until the image processing's latency has passed."""
        if self.cam_latency <= 0:
            self._fuse(d, R_WB)
        else:
            stamp = float(inputs["stamp"])
            self.pending.append((self.t if stamp < 0 else stamp, d))

    def _then(self, stamp: float):
        """The attitude when the image at ``stamp`` was taken and the vehicle's
        displacement since (the filter's own dead reckoning): the last step at or before
        the stamp in the history (the oldest kept if none)."""
        then = self._at(stamp)
        if then is None:
            return self._R_now, np.zeros(3)
        return then[2], self.moved - then[1]

    def _at(self, stamp: float):
        """The history's last step at or before ``stamp`` (the oldest kept if none; None
        while the history is empty)."""
        if not self.history:
            return None
        then = self.history[0]
        for h in self.history:
            if h[0] > stamp + 1e-9:
                break
            then = h
        return then

    def _remember(self, t, R_WB):
        """The state's time ``t``, its displacement and velocity change so far and the
        attitude, kept for the camera's latency and a step more. The state after a step's
        prediction is of the step's start t, not its end: the IMU's delta-velocity it took
        is of the step before (the inputs' change up to t), and the step's inputs (the
        attitude, a frame's pose) are of t."""
        self.history.append((t, self.moved.copy(), R_WB, self.sped.copy()))
        keep = max(self.cam_latency, self.dvl_latency) + 0.2
        while len(self.history) > 1 and self.history[1][0] < self.t - keep:
            self.history.popleft()

    def _fuse(self, detection, R_WB, shift=None):
        pose, var, hand = detection
        if hand is not None:  # the eye-in-hand camera's point: counted apart
            r = self.ekf.update_point(pose, np.diag(var), R_WB, hand[0], hand[1],
                                      float(np.max(self.att_sigma)), shift)
            self.hand_accepted += r is not None
            return
        cov = np.diag(var * self.cam_axes) * self.cam_scale
        r = self.ekf.update_camera(pose_matrix(pose), cov, R_WB, float(np.max(self.att_sigma)),
                                   shift)
        self.nis[2] = -1.0 if r is None else r
        if r is None:
            self.gated += 1
        elif self.ekf.has_landmark:  # into the filter (not a sighting still to confirm)
            self.accepted += 1
            self.last_accepted = self.t

    def step(self, t, dt, inputs):
        f = self.ekf
        self.t = t + dt
        if self.ahrs.on:
            self.ahrs.advance(dt)
        att = self._imu_attitude(inputs)
        R_WB = Rzyx(*att)
        sig = float(np.max(self.att_sigma))
        before = f.x[:6].copy() if self.delayed else None
        if self.use_dv:
            f.predict_with_delta_velocity(dt, *self._delta_velocity(inputs, R_WB, dt, sig),
                                          R_WB)
        else:
            f.predict(dt)
        if self.delayed:
            self.moved += f.x[:3] - before[:3]
            self.sped += f.x[3:6] - before[3:6]
            self._remember(t, R_WB)
        self.since_dvl += dt
        nu = np.asarray(inputs["true_nu"], float)
        if self.dvl_latency > 0:  # the ping reports the velocity of dvl_latency ago
            nu = self.nu_seen(self.t, nu)
        if self.since_dvl >= self.dvl_period - 1e-9:
            self.since_dvl = 0.0
            eta = np.asarray(inputs["true_eta"], float)
            if self.dvl.on and not self._lock(eta, inputs):
                self.dvl_lost += 1  # no ping: no update
            else:
                z = self.dvl.velocity(nu[:3]) + self.rng.normal(0.0, self.dvl_sigma, 3)
                if self.delayed and self.dvl_latency > 0:  # the ping's velocity brought to
                    then = self._at(t - self.dvl_latency)  # now by the IMU's change
                    if then is not None:                   # since its stamp (the state's
                        # time is the step's start: _remember)
                        z = z + f.attitude(R_WB).T @ (self.sped - then[3])
                self.nis[0] = f.update_dvl(z, self.dvl_sigma, R_WB, sig) or -1.0
            d = eta[2] + self.depth_bias + self.rng.normal(0.0, self.depth_sigma)
            self.nis[1] = f.update_depth(d, self.depth_sigma) or -1.0
        self._camera(inputs, R_WB)
        return self._outputs(inputs, att)

    def _lock(self, eta, inputs) -> bool:
        """Bottom lock for this ping, from the true pose and the panel's wall."""
        T_WP = pose_matrix(np.asarray(inputs["true_panel_pose"], float))
        return self.dvl.lock(Rzyx(*eta[3:]), eta[:3], T_WP[:3, 3], T_WP[:3, 2])

    def _delta_velocity(self, inputs, R_WB, dt, sigma_att):
        """The IMU's delta-velocity over the step, body frame, white noise of
        ``delta_velocity_sigma`` a sample, rotated to the world by the IMU's own attitude;
        its covariance adds the gravity the attitude's noise leaves in (g sigma_att dt). The
        truth is the change of the true world velocity over the step."""
        eta, nu = np.asarray(inputs["true_eta"], float), np.asarray(inputs["true_nu"], float)
        v = Rzyx(*eta[3:]) @ nu[:3]
        dv_true, self.v_prev = v - self.v_prev, v
        R_true = Rzyx(*eta[3:])
        dv_body = R_true.T @ dv_true + self.rng.normal(0.0, self.dv_sigma, 3)
        if self.ahrs.accel is not None:  # the accelerometers' bias over the step
            dv_body = dv_body + self.ahrs.accel * dt
        var = self.dv_sigma ** 2 + (GRAVITY * sigma_att * dt) ** 2
        return R_WB @ dv_body, var * np.eye(3)

    def _imu_attitude(self, inputs) -> np.ndarray:
        eta = np.asarray(inputs["true_eta"], float)
        att = eta[3:] + self.rng.normal(0.0, 1.0, 3) * self.att_sigma
        if self.ahrs.on:
            att = att + self.ahrs.error()
        att[2] = ssa(att[2] + self.heading_bias)
        return att

    def _outputs(self, inputs, att=None):
        f = self.ekf
        if att is None:
            att = self._imu_attitude(inputs)
        h = self.augment.hd
        if h is not None:  # the heading's error taken out of the AHRS's
            att = att.copy()
            att[2] = ssa(att[2] - f.x[h])
        R_WB = Rzyx(*att)
        nu = np.asarray(inputs["true_nu"], float)
        rates = nu[3:] + self.rng.normal(0.0, self.rate_sigma, 3)
        eta_hat = np.concatenate([f.x[:3], att])
        nu_hat = np.concatenate([R_WB.T @ f.x[3:6], rates])
        L = f.landmark
        lm = f.x[L.start:L.start + 6] if f.has_landmark else np.zeros(6)
        lsig = np.sqrt(np.diag(f.P)[L]) if f.has_landmark else np.zeros(3)
        P = f.P[L, L] if f.has_landmark else np.zeros((3, 3))
        lcov = np.array([P[0, 0], P[1, 1], P[2, 2], P[0, 1], P[0, 2], P[1, 2]])
        out = {"eta": eta_hat, "nu": nu_hat, "panel_pose": lm.copy(),
               "landmark": f.has_landmark, "position_sigma": np.sqrt(np.diag(f.P)[:3]),
               "landmark_sigma": lsig, "landmark_covariance": lcov, "nis": self.nis.copy(), "dvl_resets": f.dvl_resets,
               "camera_updates": self.accepted, "camera_gated": self.gated,
               "since_camera": self.t - self.last_accepted, "dvl_lost": self.dvl_lost,
               "camera_delay": self.camera_delay, "hand_updates": self.hand_accepted,
               "sensor_bias": self._biases(),
               "camera_calibration": self._calibration()}
        out.update(self._consistency(inputs))
        return out

    def _biases(self) -> np.ndarray:
        """The accelerometers' and the DVL's bias estimates (0 where not in the state)."""
        a, f = self.augment, self.ekf
        out = np.zeros(6)
        if a.ba is not None:
            out[:3] = f.x[a.ba]
        if a.bd is not None:
            out[3:] = f.x[a.bd]
        return out

    def _calibration(self) -> np.ndarray:
        """The camera's calibration estimate: s, th (3), dt (3) (0 when not in the state)."""
        c = self.augment.cam
        return np.zeros(7) if c is None else self.ekf.x[c:c + 7].copy()

    def _consistency(self, inputs) -> dict:
        """NEES and the vehicle-to-panel error against the truth (evaluation only)."""
        f = self.ekf
        e_p = f.x[:3] - np.asarray(inputs["true_eta"], float)[:3]
        nees = [float(e_p @ np.linalg.solve(f.P[:3, :3], e_p)), -1.0]
        rel, rsig = np.zeros(3), np.zeros(3)
        if f.has_landmark:
            L = f.landmark
            e_l = f.x[L] - np.asarray(inputs["true_panel_pose"], float)[:3]
            nees[1] = float(e_l @ np.linalg.solve(f.P[L, L], e_l))
            rel = e_l - e_p
            C = f.P[L, L] + f.P[:3, :3] - f.P[L, :3] - f.P[:3, L]
            rsig = np.sqrt(np.diag(C))
        return {"nees": np.array(nees), "relative_error": rel, "relative_sigma": rsig}
