"""Core of the vision unit: render the camera's frame from the true scene, find the panel and
the handles' angles in it (models.lib.vision). Plain numpy and OpenCV, no FMI."""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from ..lib import arm5e, vision
from ..lib.appearance import Lights
from ..lib.arm5e import pose_matrix, pose_vector
from ..lib.camera import Camera, calibration_draw, inverse, mount_draw, undistortion_maps
from ..framework.shipped import shipped
from .hand import HandCamera
from .noise import NoiseModel, visible_fraction

DEFAULT_TEMPLATE = Path(__file__).resolve().parent / "template.png"


def load_template(path: str) -> np.ndarray:
    """The panel template (8-bit grey) at ``path`` ("" for the one shipped with the unit)."""
    file = Path(path) if path else shipped(__file__, DEFAULT_TEMPLATE.name)
    img = cv2.imread(str(file), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"vision: {file} is not an image OpenCV can read")
    return img


MODES = ("image", "geometric")
HANDLE_READINGS = 8                 # frames (2 s at 4 Hz) a handle's angle is averaged over
HANDLE_TURNED = math.radians(15.0)  # a reading this far from the mean: the handle turned
_g = np.linspace(-0.5, 0.5, 9) * vision.HANDLE_PATCH_M  # 2 cm apart: no jaw slips through
_PATCH_GRID = np.array([[a, b] for a in _g for b in _g])  # the handle's patch, panel x and y
OUT_OF_VIEW = 0.5                   # less of the face in the image than this: out of view
NO_HAND = {"hand_detected": False, "hand_frames": 0, "hand_mount": np.zeros(6),
           "hand_panel_in_camera": np.zeros(6), "hand_covariance": np.zeros(6),
           "hand_inliers": 0, "hand_point": np.zeros(3), "hand_point_covariance": np.zeros(3),
           "hand_point_on_panel": np.zeros(3)}  # the eye-in-hand camera's outputs without one


def _bar(a: float) -> float:
    """An angle difference of the symmetric bar, in [-pi/2, pi/2)."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


class VisionCore:
    """Each step, in the image mode: the frame the camera takes at the vehicle's true pose
    (the panel and handles at their true poses, the preset's degradation, noise from ``seed``
    and the frame's number), the panel found in it (near the last pose first, when the last
    frame found it) and each handle's angle; the detector's covariance is scaled by the noise
    model's calibration. In the geometric mode: no image, the true relative pose and angles
    with the noise model's noise (:mod:`models.vision.noise`)."""

    def __init__(self, params):
        self.cam = Camera.from_params(params)
        self.preset = str(params["preset"])
        if self.preset not in vision.PRESETS:
            raise ValueError(f"vision: preset {self.preset!r}; allowed: "
                             f"{', '.join(vision.PRESETS)}")
        self.template = load_template(str(params["template"]))
        self.centres = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)
        self.seed = int(params["seed"])
        self.mode = str(params["mode"])
        if self.mode not in MODES:
            raise ValueError(f"vision: mode {self.mode!r}; allowed: {', '.join(MODES)}")
        self.noise = NoiseModel.load(str(params["noise_model"]))
        self.scale = np.sqrt(np.outer(self.noise.image_scale, self.noise.image_scale))
        # the camera the frames are taken with: the calibrated one (self.cam, which the detector
        # believes) off by a draw of the calibration's uncertainty, through the true lens
        lens = tuple(float(x) for x in np.ravel(params["lens_distortion"]))
        self.true_cam, calibrated = calibration_draw(
            self.cam, lens, np.ravel(params["calibration_sigma"]),
            np.random.default_rng([47, self.seed]))
        self.renderer = vision.Renderer(self.true_cam, self.template, seed=self.seed,
                                        distortion=lens,
                                        lights=Lights() if params["appearance"] else None)
        # the detector's undistortion, with its calibration of the lens (None: a pinhole)
        self.undistort = undistortion_maps(self.cam, calibrated) if any(calibrated) else None
        self.detector = vision.Detector(self.cam, self.template)
        self.T_BC = self.cam.T_BC()  # the calibrated mount, which the unit outputs
        self.mount = pose_vector(self.T_BC)
        # where the camera is: the calibrated mount off by a draw of its uncertainty; the
        # frames, the arm in them and the truth's diagnostics are taken from there
        self.true_T_BC = mount_draw(self.T_BC, np.ravel(params["mount_sigma"]),
                                    np.random.default_rng([48, self.seed]))
        self.T_CB = inverse(self.true_T_BC)
        self.draw_arm = bool(params["draw_arm"])
        self.arm = arm5e.ARM5E()
        self.arm_radius = np.asarray(params["arm_radius"], dtype=float)
        # issue 30's eye-in-hand camera (off: none, the paper's perception)
        self.hand = HandCamera(self.cam, self.template, params, self.seed, self.mode,
                               self.noise, self.scale) if params["hand_camera"] else None
        self.frames_dir = Path(str(params["frames_dir"])) if params["frames_dir"] else None
        if self.frames_dir is not None:
            self.frames_dir.mkdir(parents=True, exist_ok=True)

    def reset(self, start, inputs):
        self.k = 0
        self.t = 0.0
        self.angles = np.zeros(4)
        self.last = None
        self.found_last = False
        self.readings = [[] for _ in range(len(self.centres))]
        self.rng = np.random.default_rng([46, self.seed])
        return self._see(inputs)

    def step(self, t, dt, inputs):
        self.k += 1
        self.t = t  # the frame is taken from the inputs at the step's start
        return self._see(inputs)

    def arm_links(self, inputs):
        """The arm's links in the camera frame (5, 2, 3): base to shoulder, the upper arm,
        the elbow, the forearm to the wrist, the jaws to the grasp point; None if not drawn."""
        if not self.draw_arm:
            return None
        return vision.arm_segments(self.T_CB, arm5e.link_points(self.arm, inputs["q"]))

    def true_view(self, inputs):
        """(T_CP, the world's up in the camera frame) at the true poses."""
        T_WC = pose_matrix(inputs["eta"]) @ self.true_T_BC
        T_CP = inverse(T_WC) @ pose_matrix(inputs["panel_pose"])
        return T_CP, T_WC[:3, :3].T @ np.array([0.0, 0.0, -1.0])

    def frame(self, inputs, links=None) -> tuple[np.ndarray, np.ndarray]:
        """The rendered frame and the world's up in the camera frame, for this step (``links``:
        the arm's, if already computed for these inputs)."""
        T_CP, up = self.true_view(inputs)
        scene = vision.Scene(T_CP, self.centres, np.asarray(inputs["true_handle_angle"], float),
                             self.arm_links(inputs) if links is None else links,
                             self.arm_radius)
        img = self.renderer.render(scene, self.preset, seed=self.seed * 1_000_003 + self.k)
        return img, up

    def _reading(self, j: int, a: float) -> None:
        """A new reading of handle j: its angle becomes the mean, modulo pi, of its last
        HANDLE_READINGS readings (a single frame's is off by a few degrees); a reading more
        than HANDLE_TURNED from that mean starts afresh (the handle was turned)."""
        r = self.readings[j]
        if r and abs(_bar(a - self.angles[j])) > HANDLE_TURNED:
            r.clear()
        r.append(a)
        del r[:-HANDLE_READINGS]
        self.angles[j] = 0.5 * math.atan2(sum(math.sin(2 * x) for x in r),
                                          sum(math.cos(2 * x) for x in r))

    def _hidden(self, T_CP, centre) -> bool:
        """Whether the arm (as the unit knows it, from q) covers any of the patch the handle
        at ``centre`` is read from (a 9 x 9 grid over its square on the handle's plane): the
        jaws' edges inside the patch, before they cover the bar itself, would enter its
        Hough vote (the centre and bar ends alone let them in; issue 15)."""
        if self.links is None:
            return False
        pts = _PATCH_GRID + centre[:2]
        pts = np.column_stack([pts, np.full(len(pts), vision.HANDLE_OFFSET)])
        uv, z = self.cam.project(T_CP, pts)
        return bool(vision.occluded(self.cam, uv, self.links, self.arm_radius).any())

    def _occluded(self, inputs) -> tuple[float, int]:
        """The part of the panel's face in the image that the arm hides, and how many
        handles' centres (true geometry); sets ``in_view``, the part of the face in the
        image."""
        links = self.links = self.arm_links(inputs)
        T_CP, _ = self.true_view(inputs)
        seen = self.in_view = visible_fraction(self.true_cam, T_CP)
        if links is None:
            return 0.0, 0
        face = 0.0 if seen == 0.0 else \
            1.0 - visible_fraction(self.true_cam, T_CP, links, self.arm_radius) / seen
        c = self.centres.copy()
        c[:, 2] = vision.HANDLE_OFFSET
        uv, z = self.true_cam.project(T_CP, c)
        inside = self.true_cam.sees(uv, z)
        hidden = vision.occluded(self.true_cam, uv[inside], links, self.arm_radius)
        return face, int(hidden.sum())

    def _undistorted(self, img):
        return cv2.remap(img, self.undistort[0], self.undistort[1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT)

    def _see(self, inputs):
        self._inputs = inputs
        self.occlusion, self.handles_hidden = self._occluded(inputs)
        if self.mode == "geometric":
            return self._geometric(inputs)
        img, up = self.frame(inputs, self.links)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if self.undistort is not None:
            # the detector sees the frame through its calibration: the grey frame undistorted
            # (the colour one too where the frames are recorded, for their pictures alone)
            gray = self._undistorted(gray)
            if self.frames_dir is not None:
                img = self._undistorted(img)
        d = self.detector.detect(gray, up=up, prior=self.last if self.found_last else None)
        seen = 0
        if d is not None:
            for j, c in enumerate(self.centres):
                if self._hidden(d.T_CP, c):
                    continue  # the arm is over it: its edges are not the bar's
                a = vision.handle_angle(gray, self.cam, d.T_CP, c)
                if a is not None:
                    self._reading(j, a)
                    seen += 1
            d.covariance = d.covariance * self.scale
            self.last = d
        self.found_last = d is not None
        if self.frames_dir is not None:
            label = f"frame {self.k}" + (f": {d.inliers} inliers, {d.T_CP[2, 3]:.2f} m"
                                         if d is not None else ": no panel")
            cv2.imwrite(str(self.frames_dir / f"frame_{self.k:05d}.jpg"),
                        vision.draw(img, self.cam, d, self.centres, self.angles, label),
                        [cv2.IMWRITE_JPEG_QUALITY, 85])
        return self._outputs(d, seen)

    def _geometric(self, inputs):
        T_CP, _ = self.true_view(inputs)
        found = self.noise.detect(self.rng, self.cam, T_CP, self.links, self.arm_radius)
        seen, d = 0, None
        if found is not None:
            d = vision.Detection(found[0], found[1], 0, 0.0)
            r = float(np.linalg.norm(T_CP[:3, 3]))
            truth = np.asarray(inputs["true_handle_angle"], float)
            for j, c in enumerate(self.centres):
                H = vision.handle_patch_homography(self.cam, T_CP, c)
                if vision.handle_in_view(self.cam, H) and not self._hidden(T_CP, c):
                    self._reading(j, truth[j] + self.rng.normal(0.0, self.noise.handle(r)))
                    seen += 1
            self.last = d
        return self._outputs(d, seen)

    def _outputs(self, d, seen):
        out = dict(NO_HAND)
        if self.hand is not None:
            out = self.hand.see(self._inputs, self.k, self.preset, self.centres)
            for j, a in self.hand.readings:  # the eye-in-hand camera's, close up
                self._reading(j, a)
            seen += len(self.hand.readings)
        out |= {"detected": d is not None, "handles_seen": seen, "frame": self.k, "stamp": self.t,
               "camera_mount": self.mount,
               "occluded": self.occlusion, "handles_occluded": self.handles_hidden,
               "in_view": self.in_view, "out_of_view": self.in_view < OUT_OF_VIEW,
               "handle_angle": self.angles.copy()}
        if d is not None:
            out.update(panel_in_camera=pose_vector(d.T_CP),
                       covariance=np.diag(d.covariance).copy(), inliers=d.inliers,
                       reprojection_px=d.reprojection_px)
        else:
            out.update(panel_in_camera=pose_vector(self.last.T_CP) if self.last else np.zeros(6),
                       covariance=np.zeros(6), inliers=0, reprojection_px=0.0)
        return out
