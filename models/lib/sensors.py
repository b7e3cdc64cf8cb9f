"""The navigation sensors' errors beyond white noise (the realistic world, issue 29): a DVL
with a scale factor, a bias, bottom lock lost near the seabed, far from it or where its beams
meet the panel's wall, and random lost pings; an AHRS whose heading drifts on its gyro's bias
(a random walk) and whose roll and pitch lean on its accelerometers' biases; a depth sensor
with a bias; a sensor's latency. Every error is drawn once per run from its own seeded
generator, so switching one on leaves the others' draws (and the ideal world's noise) as they
were. Sources: docs/model/realistic.md."""
from __future__ import annotations

import math
from collections import deque

import numpy as np

GRAVITY = 9.81  # m/s^2
NO_SEABED = 1.0e4  # m: a seabed at least this deep is none (the DVL always has bottom lock)


def beam_directions(angle: float) -> np.ndarray:
    """The four Janus beams of a downward DVL (body frame, unit vectors, rows): ``angle``
    from the vertical, at azimuths 45, 135, 225 and 315 degrees from the fore axis (a
    Teledyne RDI head mounted 45 degrees to the vehicle)."""
    az = np.radians([45.0, 135.0, 225.0, 315.0])
    s, c = math.sin(angle), math.cos(angle)
    return np.column_stack([s * np.cos(az), s * np.sin(az), np.full(4, c)])


def wall_hit(origin, direction, wall_point, wall_normal, depth_limit: float) -> bool:
    """Whether the ray from ``origin`` along ``direction`` (world, NED) meets the wall (the
    plane through ``wall_point`` of normal ``wall_normal``, down to the seabed at z =
    ``depth_limit``) before the seabed."""
    d = float(np.dot(wall_normal, direction))
    if abs(d) < 1e-12:
        return False
    s = float(np.dot(wall_normal, np.asarray(wall_point) - origin)) / d
    return s > 0.0 and origin[2] + s * direction[2] < depth_limit


class DVL:
    """A bottom-tracking DVL's errors: z = (1 + s) v + b (body frame) for a ping with bottom
    lock; the white noise is the caller's (the ideal world's generator). Lock needs at least
    three good beams (a three-beam solution): a beam is good when it reaches the seabed
    (``seabed`` in world z) within ``max_altitude`` (slant range) and before the wall (the
    panel's plane, when ``wall``), and the altitude is above ``min_altitude``; a ping is also
    lost with probability ``dropout``."""

    def __init__(self, params, rng):
        g = lambda k, d=0.0: float(params.get(k, d))  # noqa: E731
        sc, bs = g("dvl_scale_sigma"), g("dvl_bias_sigma")
        self.scale = 1.0 + rng.normal(0.0, sc) if sc > 0 else 1.0
        self.bias = rng.normal(0.0, bs, 3) if bs > 0 else None
        self.seabed = g("seabed_depth", NO_SEABED)
        self.min_alt, self.max_alt = g("dvl_min_altitude"), g("dvl_max_altitude", NO_SEABED)
        self.dropout = g("dvl_dropout")
        self.wall = bool(params.get("panel_wall", False))
        self.offset = np.asarray(params.get("dvl_position", (0.0, 0.0, 0.0)), float)
        self.beams = beam_directions(g("dvl_beam_angle", math.radians(30.0)))
        self.rng = rng
        self.on = (self.scale != 1.0 or self.bias is not None or self.seabed < NO_SEABED
                   or self.dropout > 0)

    def velocity(self, nu):
        """The measured body velocity (without the white noise) of the true one."""
        if self.scale == 1.0 and self.bias is None:
            return nu
        z = self.scale * nu
        return z if self.bias is None else z + self.bias

    def good_beams(self, R_WB, p_W, wall_point, wall_normal) -> int:
        """The beams that reach the seabed (4 without a seabed)."""
        if self.seabed >= NO_SEABED:
            return 4
        o = p_W + R_WB @ self.offset
        altitude = self.seabed - o[2]
        if altitude < self.min_alt:
            return 0
        good = 0
        for b in self.beams:
            d = R_WB @ b
            if d[2] <= 0 or (self.seabed - o[2]) / d[2] > self.max_alt:
                continue
            if self.wall and wall_hit(o, d, wall_point, wall_normal, self.seabed):
                continue
            good += 1
        return good

    def lock(self, R_WB, p_W, wall_point, wall_normal) -> bool:
        """Whether this ping has bottom lock (draws the random dropout only when it is on)."""
        if not self.on:
            return True
        if self.good_beams(R_WB, p_W, wall_point, wall_normal) < 3:
            return False
        return not (self.dropout > 0 and self.rng.random() < self.dropout)


class AHRS:
    """The attitude's slow errors: the heading drifts by the z gyro's bias b (turn-on draw of
    ``gyro_bias_sigma``, then a random walk of ``gyro_bias_walk`` per square-root second);
    roll and pitch lean by the accelerometers' biases over g (an AHRS levels on gravity); the
    accelerometers' bias also enters the delta-velocity."""

    def __init__(self, params, rng):
        self.b_g = float(params.get("gyro_bias_sigma", 0.0))
        self.walk = float(params.get("gyro_bias_walk", 0.0))
        s_a = float(params.get("accel_bias_sigma", 0.0))
        self.rng = rng
        self.gyro = rng.normal(0.0, self.b_g) if self.b_g > 0 else 0.0
        self.accel = rng.normal(0.0, s_a, 3) if s_a > 0 else None
        self.heading = 0.0
        self.on = self.b_g > 0 or self.walk > 0 or self.accel is not None
        # an accelerometer bias b levels the AHRS on a gravity tilted by b / g
        self.lean = np.zeros(3) if self.accel is None else \
            np.array([self.accel[1] / GRAVITY, -self.accel[0] / GRAVITY, 0.0])

    def advance(self, dt: float) -> None:
        """The heading's error over dt (the bias first walks, then integrates)."""
        if self.walk > 0:
            self.gyro += self.walk * math.sqrt(dt) * self.rng.standard_normal()
        self.heading += self.gyro * dt

    def error(self) -> np.ndarray:
        """The attitude's error now (roll, pitch, heading; rad)."""
        e = self.lean.copy()
        e[2] += self.heading
        return e


class Delay:
    """A signal seen ``latency`` late: push the present value with its time, get the latest
    one pushed at least ``latency`` before (the first one until then)."""

    def __init__(self, latency: float):
        self.latency = latency
        self.buf: deque = deque()

    def __call__(self, t: float, value):
        if self.latency <= 0:
            return value
        buf = self.buf
        buf.append((t, np.array(value, copy=True)))
        while len(buf) > 1 and buf[1][0] <= t - self.latency + 1e-9:
            buf.popleft()
        return buf[0][1]
