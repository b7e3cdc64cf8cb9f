"""The panel's appearance in the realistic world (issue 29): the frames drawn from the panel's
own texture under the vehicle's lights, not the detector's template. The texture is another
image of the same panel; the lamp's irradiance falls off with the range squared and the beam's
angle, the auto exposure holding the panel's centre; the glint is brightest across the view;
marine snow only adds light; the detector still finds the panel in these frames."""
from __future__ import annotations

import math

import numpy as np

from models.lib import vision
from models.lib.appearance import (
    Lights,
    glint_strength,
    irradiance,
    light_field,
    marine_snow,
    panel_texture,
)
from models.lib.camera import Camera
from models.vision import UNIT
from models.vision.noise import random_view

L = Lights()
CAM = Camera()


def test_the_panel_s_own_texture_is_another_image_of_the_same_panel():
    tpl = vision.make_template(0)
    tex = panel_texture(tpl, seed=0)
    assert tex.shape == (2 * tpl.shape[0], 2 * tpl.shape[1])
    small = tex[::2, ::2].astype(float)
    r = np.corrcoef(small.ravel(), tpl.astype(float).ravel())[0, 1]
    assert 0.8 < r < 0.99  # the same layout, not the same picture
    assert np.abs(small - tpl).mean() > 5.0
    np.testing.assert_array_equal(tex, panel_texture(tpl, seed=0))


def test_the_lamp_s_irradiance_falls_with_the_range_squared_and_the_beam_s_angle():
    one = irradiance(L, np.array([1.0]), np.array([2.0]), 2.0, 0.2)
    np.testing.assert_allclose(one, 1.0)  # the auto exposure's target
    far = irradiance(L, np.array([1.0]), np.array([4.0]), 2.0, 0.2)
    np.testing.assert_allclose(far, 0.25 * math.exp(-0.2 * 2.0))
    np.testing.assert_allclose(L.beam(np.cos(L.beam_sigma)), math.exp(-0.5))
    r = vision.Renderer(CAM, vision.make_template(0), lights=L)
    field = light_field(L, r.rays, r.ray_norm)
    assert field[240, 320] > 0.999 and field[0, 0] < field[240, 100] < field[240, 320]


def test_the_glint_is_brightest_on_a_bar_across_the_view_and_none_along_it():
    p = np.array([0.0, 0.0, 1.5])
    assert glint_strength(L, np.array([1.0, 0.0, 0.0]), p) > 0.99
    assert glint_strength(L, np.array([0.0, 0.0, 1.0]), p) < 1e-9
    tilted = glint_strength(L, np.array([1.0, 0.0, 0.3]), p)
    assert 0.0 < tilted < glint_strength(L, np.array([1.0, 0.0, 0.1]), p)


def test_marine_snow_only_adds_light_and_is_fresh_each_frame():
    img = np.full((480, 640, 3), 60, np.uint8)
    beam = light_field(L, vision.Renderer(CAM, vision.make_template(0)).rays,
                       vision.Renderer(CAM, vision.make_template(0)).ray_norm)
    a, b = img.copy(), img.copy()
    marine_snow(a, CAM, L, beam, 2.0, (0.39, 0.19, 0.46), seed=1)
    marine_snow(b, CAM, L, beam, 2.0, (0.39, 0.19, 0.46), seed=2)
    assert np.all(a >= img) and (a != img).any(axis=2).sum() > 100
    assert not np.array_equal(a, b)


def test_the_detector_finds_the_panel_under_the_lights_from_its_template():
    """20 random views 1.2 to 3 m back, moderate water: the panel found in at least 18, its
    position within 2 cm in all but one (the template is not the panel's picture any more)."""
    core, _ = UNIT.make_core({"appearance": True})
    assert core.renderer.lights is not None
    rng = np.random.default_rng(1)
    errs = []
    for i in range(20):
        T, up, _ = random_view(rng, core.cam, back=(1.2, 3.0), lateral=0.2, height=0.1,
                               roll=0.05, pitch=0.05, yaw=0.1)
        img = core.renderer.render(vision.Scene(T, core.centres, np.zeros(4)), "moderate",
                                   seed=i)
        d = core.detector.detect(img, up=up)
        if d is not None:
            errs.append(float(np.linalg.norm(d.T_CP[:3, 3] - T[:3, 3])))
    assert len(errs) >= 18
    assert sorted(errs)[-2] < 0.02
    off, _ = UNIT.make_core()
    assert off.renderer.lights is None
