"""``valvesim bench vision``: on frames of the panel at 1, 2 and 3 m (preset moderate), each
figure beside ORB's detect-and-compute alone on the same frame, measured in the same run: the
detector's ORB (2000 features) on the frame as the detector hands it to ORB (grey, CLAHE-
equalised; on the frame's plain grey ORB finds fewer keypoints in the veil at range, and that
figure is printed too):

1. rendering a frame (:class:`models.lib.vision.Renderer`); budget: at most 1.0 times the
   baseline;
2. detection of the panel and the four handles' angles from scratch; budget: at most 2.5 times;
3. the same with the previous frame's detection as the prior (its inliers tracked into this
   frame by optical flow); budget: at most 1.0 times.

Figures are medians of interleaved repeats. The budgets are issue 13's.
"""
from __future__ import annotations

import math
import statistics

import cv2
import numpy as np

from models.framework.timing import Report
from models.framework.timing import per_call as _timed
from models.lib import vision
from models.lib.arm5e import pose_matrix
from models.lib.camera import Camera, inverse
from models.vision.core import load_template

BUDGETS = {"render": 1.0, "scratch": 2.5, "prior": 1.0}


def run_vision_bench(quick: bool = False, out=None) -> dict:
    cam = Camera()
    tpl = load_template("")
    ren, det = vision.Renderer(cam, tpl), vision.Detector(cam, tpl)
    T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])
    centres = np.array([-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                        0.25, -0.125, 0.11]).reshape(4, 3)
    repeats, n = (3, 5) if quick else (7, 20)
    r = Report(f"valvesim bench vision  (640 x 480, preset moderate; median of {repeats} "
               "interleaved repeats)", out)
    figures = {}
    for back in (1.0, 2.0, 3.0):
        eta = np.array([3.5 - back - 0.45, 0.05, 1.0 - back * math.tan(cam.pitch) + 0.12,
                        0.0, 0.0, 0.05])
        T_WC = pose_matrix(eta) @ cam.T_BC()
        T = inverse(T_WC) @ T_WP
        up = T_WC[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        scene = vision.Scene(T, centres, np.array([0.0, 0.5, -0.5, 1.0]))
        img = ren.render(scene, "moderate", seed=1)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        eq = det.clahe.apply(gray)
        # the previous frame: 0.25 s earlier, the vehicle 3 cm further back and 1 cm aside
        T_prev = inverse(pose_matrix(eta - [0.03, 0.01, 0, 0, 0, 0]) @ cam.T_BC()) @ T_WP
        prior = det.detect(ren.render(vision.Scene(T_prev, centres, scene.angles), "moderate",
                                      seed=3), up=up)

        def full(p=None):
            d = det.detect(img, up=up, prior=p)
            if d is not None:
                for c in centres:
                    vision.handle_angle(gray, cam, d.T_CP, c)

        rows = {k: [] for k in ("orb", "orb_plain", "render", "scratch", "prior")}
        for _ in range(repeats):
            rows["orb"].append(_timed(lambda: det.orb.detectAndCompute(eq, None), n))
            rows["orb_plain"].append(_timed(lambda: det.orb.detectAndCompute(gray, None), n))
            rows["render"].append(_timed(lambda: ren.render(scene, "moderate", seed=2), n))
            rows["scratch"].append(_timed(full, n))
            rows["prior"].append(_timed(lambda: full(prior), n))
        ms = {k: 1e3 * statistics.median(v) for k, v in rows.items()}
        r.note(f"panel at {back:g} m (ORB's detect-and-compute alone: {ms['orb']:.2f} ms; on "
               f"the plain grey frame {ms['orb_plain']:.2f} ms)")
        for key, label in (("render", "rendering a frame"),
                           ("scratch", "detection, panel and handles, from scratch"),
                           ("prior", "detection, with the previous pose")):
            r.row(f"  {label} [ms]", ms[key], ms["orb"], f"<= {BUDGETS[key]:g} x",
                  ms[key] / ms["orb"] <= BUDGETS[key])
        figures[back] = ms
    return figures
