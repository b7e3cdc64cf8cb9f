"""The vision unit: the front camera's frame rendered from the true scene, the panel found in
it by ORB, a RANSAC homography and PnP, and the handles' angles by a Hough vote on each
handle's own plane (paper III-C; DESIGN 4.3; :mod:`models.lib.vision`).

Frames: C, the camera frame, is OpenCV's optical frame (z forward, x right, y down), mounted at
T_BC (:mod:`models.lib.camera`); P the panel frame (:mod:`models.lib.valve_task`). ``panel_in_camera``
is T_CP as (x, y, z, roll, pitch, yaw), ZYX angles of R_CP.
"""
import os
from pathlib import Path

from ..framework.ports import INT32, Input, Output, Param, UnitSpec
from ..lib.camera import Camera
from ..lib.vision import PRESETS
from .core import MODES, VisionCore, load_template
from .noise import NoiseModel

_POSE = ("m",) * 3 + ("rad",) * 3
UDG = "udg_pandora udg_pandora_sim/config/visual_detector.yaml (DESIGN 4.3)"

PORTS = (
    Input("eta", 6, _POSE, "the vehicle's true pose (the camera is where the vehicle is)"),
    Input("panel_pose", 6, _POSE, "the panel's true pose in the world"),
    Input("true_handle_angle", 4, "rad", "the handles' true angles (the panel's)"),
    Input("q", 4, "rad", "the arm's joint angles (drawn in front of the camera; see draw_arm)"),
    Output("detected", 1, "1", "the panel was found in this frame", type="Boolean"),
    Output("stamp", 1, "s", "the time this frame was taken"),
    Output("panel_in_camera", 6, _POSE, "T_CP, the panel's pose in the camera frame (the last "
           "found while none is)"),
    Output("covariance", 6, ("m2",) * 3 + ("rad2",) * 3, "the diagonal of its covariance "
           "(translation, rotation vector in the camera frame): the detector's for 1 px of pixel "
           "noise, calibrated by the noise model; the model's own in the geometric mode; 0 when "
           "not found"),
    Output("inliers", 1, "1", "RANSAC inliers of the homography", type="Integer"),
    Output("reprojection_px", 1, "px", "mean reprojection error of the inliers"),
    Output("handle_angle", 4, "rad", "the handles' angles: the mean, modulo pi, of each one's "
           "last 8 readings (the last where none now)"),
    Output("handles_seen", 1, "1", "how many handles' angles this frame gave", type="Integer"),
    Output("camera_mount", 6, _POSE, "T_BC, the camera's pose in the vehicle frame (its optical "
           "frame; for the navigation unit)"),
    Output("occluded", 1, "1", "the fraction of the panel's face in the image that the arm "
           "hides (from the true geometry)"),
    Output("handles_occluded", 1, "1", "how many handles' centres in the image the arm hides "
           "(true geometry)", type="Integer"),
    Output("in_view", 1, "1", "the fraction of the panel's face inside the image (true "
           "geometry, the arm aside)"),
    Output("out_of_view", 1, "1", "less than half the panel's face is in the image (chosen: "
           "the noise model's lowest bin of that fraction; core.OUT_OF_VIEW)", type="Boolean"),
    Output("frame", 1, "1", "the frame's number (0 at the start): a new one is a new detection",
           type="Integer"),
    Output("hand_detected", 1, "1", "the eye-in-hand camera found the panel in this step's "
           "frame (hand_camera)", type="Boolean"),
    Output("hand_frames", 1, "1", "the eye-in-hand camera's frames so far (a new one with "
           "hand_detected: a new detection)", type="Integer"),
    Output("hand_panel_in_camera", 6, _POSE, "T_CP of the eye-in-hand camera (0 when not "
           "found)"),
    Output("hand_covariance", 6, ("m2",) * 3 + ("rad2",) * 3, "its covariance's diagonal, as "
           "covariance's"),
    Output("hand_mount", 6, _POSE, "the eye-in-hand camera's calibrated pose in the vehicle "
           "frame at this frame: the arm's grasp frame (from q) times hand_mount_position and "
           "tilt"),
    Output("hand_inliers", 1, "1", "RANSAC inliers of the eye-in-hand detection",
           type="Integer"),
    Output("hand_point", 3, "m", "the valve centre nearest the eye-in-hand camera, in its frame "
           "(what a close view of the face fixes best; 0 when not found)"),
    Output("hand_point_covariance", 3, "m2", "its variances: the detection's translation's "
           "and its rotation's about the panel's origin"),
    Output("hand_point_on_panel", 3, "m", "that valve centre in the panel frame"),
    *Camera.param_ports(),
    Param("preset", 1, "", "underwater degradation: clean, mild, moderate, severe",
          default="moderate", type="String", source="DESIGN 4.3"),
    Param("template", 1, "", "the panel template image; empty: the one shipped with the unit "
          "(valvesim template --seed 0)", default="", type="String", source="chosen",
          file=True),
    Param("valve_centres", 12, "m", "valve centres in the panel frame, (x, y, z) x 4",
          default=(-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                   0.25, -0.125, 0.11), source=UDG),
    Param("mode", 1, "", "image: render each frame and detect in it; geometric: the true pose "
          "with the noise model's noise, no image (for sweeps)", default="image",
          type="String", source="chosen: image, the paper's perception"),
    Param("noise_model", 1, "", "the geometric mode's noise model and the image mode's "
          "covariance calibration; empty: the one shipped with the unit (valvesim noise-model)",
          default="", type="String", source="measured by valvesim noise-model", file=True),
    Param("draw_arm", 1, "1", "draw the ARM5E's links (its default geometry at the input q) "
          "where they are in front of the camera", default=True, type="Boolean",
          source="chosen: the arm hides the panel in a real camera too"),
    Param("arm_radius", 5, "m", "the links' radii: base, upper arm, elbow, forearm, jaws",
          default=(0.05, 0.045, 0.045, 0.04, 0.02),
          source="chosen: CSIP Micro ARM 5E, links about 90 mm across (DESIGN 4.2)", min=0.0),
    Param("seed", 1, "1", "the frames' noise", default=0, type="Integer",
          source="scenario seed", min=0, max=INT32[1]),
    Param("lens_distortion", 5, "1", "the true lens's distortion, OpenCV's k1, k2, p1, p2, k3 "
          "(image mode): the frames are rendered through it and the detector undistorts them "
          "with its calibration of it; 0: a pinhole", default=(0.0,) * 5,
          source="chosen: 0, the ideal world's pinhole (the realistic world's value is stated "
          "where it is set)"),
    Param("calibration_sigma", 3, ("1", "px", "1"), "the camera calibration's uncertainty "
          "(image mode): the focal lengths' relative standard deviation, the principal "
          "point's, the distortion coefficients' relative one; the true camera is drawn from "
          "it with the seed, the detector believes the calibrated one (the intrinsics above)",
          default=(0.0, 0.0, 0.0), min=0.0,
          source="chosen: 0, a perfectly calibrated camera (the ideal world)"),
    Param("mount_sigma", 2, ("m", "rad"), "the camera mount's calibration uncertainty: its "
          "position's standard deviation per axis, its rotation's; the true mount is drawn "
          "from it with the seed (the frames are taken from there), the unit outputs the "
          "calibrated one (camera_mount)", default=(0.0, 0.0), min=0.0,
          source="chosen: 0, a perfectly calibrated mount (the ideal world)"),
    Param("appearance", 1, "1", "the panel drawn from its own model (another resolution, "
          "fouling, another day's light) under the vehicle's lights (beam, backscatter, "
          "glints on the handles, marine snow), image mode; off: the detector's template "
          "warped into the frame, daylight", default=False, type="Boolean",
          source="chosen: off, the ideal world (models.lib.appearance; "
          "docs/model/realistic.md)"),
    Param("hand_camera", 1, "1", "an eye-in-hand camera on the wrist (issue 30's fix): its "
          "frames rendered and searched for the panel within hand_range of it, the camera "
          "model the front camera's, its calibration and mount drawn as that one's",
          default=False, type="Boolean", source="chosen: off, the paper's vehicle, whose one "
          "camera is the front one (the robust method: on)"),
    Param("hand_mount_position", 3, "m", "the eye-in-hand camera in the grasp frame (x along "
          "the approach, z across the jaws)", default=(-0.30, 0.0, -0.07),
          source="chosen: on the wrist 30 cm behind the grasp point, 7 cm off the jaws' axis: "
          "at the grasp 0.41 m from the panel's face, where its detection is good to 2 mm "
          "(0.25 m: 1 to 2 cm in depth; measured, docs/model/methods.md)"),
    Param("hand_mount_tilt", 1, "rad", "its optical axis turned from the approach toward the "
          "jaws' axis", default=0.2292, source="chosen: atan(0.07 / 0.30), the axis through "
          "the grasp point", min=-1.5, max=1.5),
    Param("hand_focal", 1, "px", "the eye-in-hand camera's focal length (the front camera's "
          "640 x 480 sensor and principal point)", default=514.68, min=1.0,
          source="chosen: the front camera's (the robust method: 320 px, a 90 deg horizontal "
          "view, a wide lens as eye-in-hand cameras carry: at the grasp it sees 0.9 m of the "
          "face, the panel nearly whole, where the front camera's 50 deg saw a 0.4 m patch "
          "and its detections fell to 20 inliers, some 2 cm off)"),
    Param("hand_range", 1, "m", "the eye-in-hand camera's frames are taken within this "
          "distance of the panel's centre", default=1.2, min=0.0,
          source="chosen: from 1.2 m in, where the front camera still sees the panel whole"),
    Param("frames_dir", 1, "", "a folder to save every frame in, the detection drawn on it "
          "(frame_NNNNN.jpg; made if missing); empty: none saved", default="", type="String",
          source="chosen"),
)

def check(params) -> list:
    """The parameters the port table cannot check: the mode and preset's choices, the noise
    model's and the template's files, frames only where there are images."""
    out = []
    if params["mode"] not in MODES:
        out.append(("mode", f"{params['mode']!r} is not a mode", ", ".join(MODES)))
    if params["preset"] not in PRESETS:
        out.append(("preset", f"{params['preset']!r} is not a preset", ", ".join(PRESETS)))
    for name, load, what in (("noise_model", NoiseModel.load, "noise model"),
                             ("template", load_template, "template")):
        try:
            load(str(params[name]))
        except ValueError as e:
            out.append((name, str(e), f"a {what} file (or empty for the shipped one)"))
    if params["mode"] == "geometric" and params["frames_dir"]:
        out.append(("frames_dir", "the geometric mode renders no frames to save",
                    'empty, or mode = "image"'))
    elif params["frames_dir"]:
        why = _unwritable(Path(str(params["frames_dir"])).expanduser())
        if why:
            out.append(("frames_dir", f"{params['frames_dir']!r} {why}", "a folder this user "
                        "can write, or one that can be made (empty: no frames saved)"))
    return out


def _unwritable(folder: Path) -> str:
    """Why frames cannot be saved in ``folder`` (made if missing), or ""."""
    if folder.exists():
        if not folder.is_dir():
            return "is a file, not a folder"
        return "" if os.access(folder, os.W_OK | os.X_OK) else "is a folder this user cannot " \
            "write"
    parent = folder.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot be made: {parent} is a file"
    return "" if os.access(parent, os.W_OK | os.X_OK) else \
        f"cannot be made: this user cannot write {parent}"


UNIT = UnitSpec(name="vision", description="front camera rendered from the true scene; panel "
                "pose by ORB, homography and PnP; handle angles by Hough", ports=PORTS,
                core=VisionCore, default_step=0.25, check=check)
