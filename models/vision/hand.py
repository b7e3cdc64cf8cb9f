"""The eye-in-hand camera (issue 30's ``hand_camera`` fix): a camera on the ARM5E's wrist,
behind the grasp point, looking along the approach. In the final approach, where the vehicle's
camera has lost the panel, it sees the panel's face around the handle from 0.3 to 1 m: the
same renderer draws its frames (its own calibration draw, lens and noise), the same detector
finds the panel in them (ORB, homography, PnP on the template), and the navigation fuses the
detection with the arm's kinematics as the camera's mount; the handles in its view are read
close up (the Hough vote of the front camera's). The gripper itself is not drawn in its view:
its jaws, in front of it only in the last centimetres, would hide the bar's middle there.
Plain numpy and OpenCV, no FMI."""
from __future__ import annotations

import cv2
import numpy as np

from ..lib import arm5e, vision
from ..lib.appearance import Lights
from ..lib.arm5e import pose_matrix, pose_vector
from ..lib.ekf import skew
from ..lib.camera import Camera, calibration_draw, hand_mount, inverse, mount_draw, \
    undistortion_maps, with_intrinsics


class HandCamera:
    """Frames only within ``reach`` (m) of the panel's centre (the true distance: farther, the
    detector finds nothing the vehicle's camera does not, and the frame is not worth its
    cost). The calibration's and the mount's errors are drawn as the vehicle camera's, from
    generators of their own (switching the hand camera on leaves every other draw as it was).
    ``T_GC`` the calibrated mount in the grasp frame."""

    def __init__(self, cam: Camera, template, params, seed: int, mode: str, noise, scale):
        f = float(params["hand_focal"])  # its lens: the front camera's sensor, a wider view
        cam = with_intrinsics(cam, f, f, cam.cx, cam.cy)
        self.cam, self.mode, self.noise, self.scale = cam, mode, noise, scale
        self.reach = float(params["hand_range"])
        self.T_GC = hand_mount(np.ravel(params["hand_mount_position"]),
                               float(params["hand_mount_tilt"]))
        lens = tuple(float(x) for x in np.ravel(params["lens_distortion"]))
        true_cam, calibrated = calibration_draw(cam, lens, np.ravel(params["calibration_sigma"]),
                                                np.random.default_rng([54, seed]))
        self.true_T_GC = mount_draw(self.T_GC, np.ravel(params["mount_sigma"]),
                                    np.random.default_rng([55, seed]))
        self.seed = seed
        if mode == "image":
            self.renderer = vision.Renderer(true_cam, template, seed=seed + 7919,
                                            distortion=lens,
                                            lights=Lights() if params["appearance"] else None)
            self.undistort = undistortion_maps(cam, calibrated) if any(calibrated) else None
            self.detector = vision.Detector(cam, template)
        self.arm = arm5e.ARM5E()
        self.rng = np.random.default_rng([56, seed])
        self.last, self.found_last = None, False
        self.frames = 0

    def see(self, inputs, k: int, preset: str, centres) -> dict:
        """This step's hand frame (when near), detected in: the outputs' hand part, and in
        ``readings`` the handles' angles it gave, (index, angle) pairs."""
        self.readings = []
        T_BG = pose_matrix(arm5e.grasp_pose(self.arm, inputs["q"]))
        T_WC = pose_matrix(inputs["eta"]) @ T_BG @ self.true_T_GC
        T_CP = inverse(T_WC) @ pose_matrix(inputs["panel_pose"])
        d = None
        if np.linalg.norm(T_CP[:3, 3]) <= self.reach and T_CP[2, 3] > 0:
            self.frames += 1
            if self.mode == "image":
                d = self._image(inputs, T_CP, T_WC, k, preset, centres)
            else:
                found = self.noise.detect(self.rng, self.cam, T_CP, None, None)
                d = None if found is None else vision.Detection(found[0], found[1], 0, 0.0)
                if d is not None:
                    truth = np.asarray(inputs["true_handle_angle"], float)
                    for j, c in enumerate(centres):
                        H = vision.handle_patch_homography(self.cam, T_CP, c)
                        if vision.handle_in_view(self.cam, H):
                            r = float(np.linalg.norm(T_CP[:3, :3] @ c + T_CP[:3, 3]))
                            self.readings.append(
                                (j, truth[j] + self.rng.normal(0.0, self.noise.handle(r))))
        if d is not None:
            self.last = d
        self.found_last = d is not None
        out = {"hand_detected": d is not None, "hand_frames": self.frames,
               "hand_mount": pose_vector(T_BG @ self.T_GC)}
        if d is not None:
            out.update(hand_panel_in_camera=pose_vector(d.T_CP),
                       hand_covariance=np.diag(d.covariance).copy(), hand_inliers=d.inliers,
                       **self._point(d, centres))
        else:
            out.update(hand_panel_in_camera=np.zeros(6), hand_covariance=np.zeros(6),
                       hand_inliers=0, hand_point=np.zeros(3),
                       hand_point_covariance=np.zeros(3), hand_point_on_panel=np.zeros(3))
        return out

    @staticmethod
    def _point(d, centres) -> dict:
        """The valve centre nearest the camera, as the detection puts it in the camera frame,
        with its variances: the translation's and the rotation's about the panel's origin
        (a patch's view fixes the points in it, not the panel's centre far outside)."""
        pts = centres @ d.T_CP[:3, :3].T + d.T_CP[:3, 3]
        j = int(np.argmin(np.linalg.norm(pts, axis=1)))
        arm = d.T_CP[:3, :3] @ centres[j]
        S = np.diag(np.diag(d.covariance))
        J = np.hstack([np.eye(3), -skew(arm)])  # d(R c + t) = dt - [R c]x dphi
        return {"hand_point": pts[j], "hand_point_covariance": np.diag(J @ S @ J.T).copy(),
                "hand_point_on_panel": np.asarray(centres[j], float).copy()}

    def _image(self, inputs, T_CP, T_WC, k, preset, centres):
        scene = vision.Scene(T_CP, centres, np.asarray(inputs["true_handle_angle"], float),
                             None, None)
        img = self.renderer.render(scene, preset, seed=self.seed * 1_000_033 + k)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if self.undistort is not None:
            gray = cv2.remap(gray, self.undistort[0], self.undistort[1], cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT)
        up = T_WC[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        d = self.detector.detect(gray, up=up, prior=self.last if self.found_last else None)
        if d is not None:
            d.covariance = d.covariance * self.scale
            for j, c in enumerate(centres):  # the handles in its view, read close up
                a = vision.handle_angle(gray, self.cam, d.T_CP, c)
                if a is not None:
                    self.readings.append((j, a))
        return d
