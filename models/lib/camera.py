"""The Girona500's front camera: a pinhole at its mount (DESIGN 4.3), in OpenCV's optical frame.

Frames: the camera frame C is OpenCV's optical frame, z forward (the optical axis), x right, y
down in the image; T_BC its pose in the vehicle (body) frame B (x forward, y starboard, z down).
Looking straight ahead, C's axes are B's (y, z, x); the mount pitches it ``pitch`` down about
B's y axis. Pixels: u to the right, v down, from the top-left corner.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import params as _params
from .params import POSITIVE

_p = _params.sourced
PANDORA = "udg_pandora pandoraLand.xml (left_front), UWSim ConfigXMLParser.h (DESIGN 4.3)"

# C looking straight ahead, in B: x_C = y_B (right), y_C = z_B (down), z_C = x_B (forward)
R_B_OPTICAL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class Camera(_params.Sourced):
    """Intrinsics and mount of the front camera."""

    width: float = _p(640.0, "px", "image width", PANDORA, min=1.0)
    height: float = _p(480.0, "px", "image height", PANDORA, min=1.0)
    fx: float = _p(514.68, "px", "focal length along u (UWSim's vertical fov of 50 deg)",
                   PANDORA, min=POSITIVE)
    fy: float = _p(514.68, "px", "focal length along v", PANDORA, min=POSITIVE)
    cx: float = _p(320.0, "px", "principal point u", PANDORA)
    cy: float = _p(240.0, "px", "principal point v", PANDORA)
    mount_position: tuple = _p((0.45, -0.06, -0.12), "m", "camera centre in the vehicle frame",
                               "udg_pandora pandoraLand.xml (DESIGN 4.3)")
    pitch: float = _p(math.radians(10.0), "rad", "the mount's tilt below the vehicle's x axis",
                      "udg_pandora pandoraLand.xml: scene rpy (-1.74, 0, 1.57) (DESIGN 4.3)",
                      min=-math.pi / 2, max=math.pi / 2)

    def K(self) -> np.ndarray:
        """The intrinsic matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def T_BC(self) -> np.ndarray:
        """The camera frame in the vehicle frame (4, 4): tilted down by ``pitch``."""
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # Ry(-pitch): nose down
        T = np.eye(4)
        T[:3, :3] = Ry.T @ R_B_OPTICAL
        T[:3, 3] = self.mount_position
        return T

    def project(self, T_CX, points) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) and depths z_C (N,) of ``points`` (N, 3) given in frame X, T_CX the
        pose of X in the camera frame."""
        P = np.asarray(points, dtype=float) @ T_CX[:3, :3].T + T_CX[:3, 3]
        z = P[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack([self.fx * P[:, 0] / z + self.cx,
                                  self.fy * P[:, 1] / z + self.cy])
        return uv, z

    def sees(self, uv, z, margin: float = 0.0) -> np.ndarray:
        """Which projected points lie in front of the camera and inside the image."""
        return (z > 0) & (uv[:, 0] >= margin) & (uv[:, 0] <= self.width - 1 - margin) & \
            (uv[:, 1] >= margin) & (uv[:, 1] <= self.height - 1 - margin)


def inverse(T) -> np.ndarray:
    """The inverse of a rigid transform (4, 4)."""
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


# A lens's distortion is OpenCV's model: radial k1, k2, tangential p1, p2, radial k3 (the
# order cv2 takes); all 0 is a pinhole.


def with_intrinsics(cam: Camera, fx: float, fy: float, cx: float, cy: float) -> Camera:
    """``cam`` with other intrinsics (its size and mount kept)."""
    return dataclasses.replace(cam, fx=float(fx), fy=float(fy), cx=float(cx), cy=float(cy))


def calibration_draw(cam: Camera, distortion, sigma, rng) -> tuple[Camera, tuple]:
    """(the true camera, the calibrated distortion) of a camera whose calibration is
    ``cam`` and the lens ``distortion``, for a calibration of uncertainty ``sigma`` = (the focal
    lengths' relative standard deviation, the principal point's in px, the distortion
    coefficients' relative one): the true intrinsics differ from the calibrated ones by a
    draw of ``rng`` (the detector believes ``cam``), the calibrated distortion from the true
    lens's by another. All sigmas 0: (cam, distortion) themselves."""
    s_f, s_c, s_d = (float(x) for x in sigma)
    n = rng.standard_normal(9)
    true = with_intrinsics(cam, cam.fx * (1.0 + s_f * n[0]), cam.fy * (1.0 + s_f * n[1]),
                           cam.cx + s_c * n[2], cam.cy + s_c * n[3])
    calibrated = tuple(float(k) * (1.0 + s_d * e) for k, e in zip(distortion, n[4:]))
    return true, calibrated


def mount_draw(T_BC: np.ndarray, sigma, rng) -> np.ndarray:
    """The camera's true mount (4, 4) in the vehicle frame, for a calibrated mount ``T_BC`` of
    uncertainty ``sigma`` = (position's standard deviation per axis, m; rotation's per axis,
    rad), as a draw of ``rng``: T_BC times a small rigid motion in the camera's frame (the
    rotation a rotation vector). Both sigmas 0: ``T_BC`` itself."""
    s_p, s_r = (float(x) for x in sigma)
    if s_p == 0.0 and s_r == 0.0:
        return T_BC
    n = rng.standard_normal(6)
    D = np.eye(4)
    D[:3, :3] = cv2.Rodrigues(s_r * n[3:])[0]
    D[:3, 3] = s_p * n[:3]
    return T_BC @ D


def distortion_maps(cam: Camera, distortion) -> tuple[np.ndarray, np.ndarray]:
    """(map_x, map_y) for ``cv2.remap``: for each pixel of the lens's (distorted) image, where
    it is in the ideal pinhole image of ``cam``. Remapping a pinhole rendering with them gives
    what the lens sees."""
    W, H = int(cam.width), int(cam.height)
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], axis=-1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(pts, cam.K(), np.asarray(distortion, float), None, cam.K(),
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40,
                                        1e-9))
    und = und.reshape(H, W, 2).astype(np.float32)
    return und[..., 0].copy(), und[..., 1].copy()


def undistortion_maps(cam: Camera, distortion) -> tuple[np.ndarray, np.ndarray]:
    """(map_x, map_y) for ``cv2.remap``: for each pixel of the pinhole image of ``cam``, where
    it is in the lens's (distorted) image: the detector's undistortion with its calibration."""
    W, H = int(cam.width), int(cam.height)
    return cv2.initUndistortRectifyMap(cam.K(), np.asarray(distortion, float), None, cam.K(),
                                       (W, H), cv2.CV_32FC1)


def distort_points(cam: Camera, distortion, uv) -> np.ndarray:
    """Pinhole pixels (N, 2) of ``cam`` as the lens ``distortion`` images them."""
    K = cam.K()
    xy = (np.asarray(uv, float) - K[:2, 2]) / np.array([cam.fx, cam.fy])
    obj = np.column_stack([xy, np.ones(len(xy))])
    out, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, np.asarray(distortion, float))
    return out.reshape(-1, 2)


def hand_mount(position, tilt: float) -> np.ndarray:
    """The eye-in-hand camera's pose in the gripper's grasp frame G (4, 4): at ``position``
    (G's x along the approach, z across the jaws), its optical axis along G's x turned by
    ``tilt`` toward G's +z (toward the jaws' axis when the camera sits on their -z side), the
    image's x along G's y."""
    c, s = math.cos(tilt), math.sin(tilt)
    z_C = np.array([c, 0.0, s])
    x_C = np.array([0.0, 1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x_C, np.cross(z_C, x_C), z_C])
    T[:3, 3] = np.asarray(position, float)
    return T
