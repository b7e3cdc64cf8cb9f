"""The panel's appearance in the realistic world (issue 29): the frames drawn from the panel's
own model, not by warping the detector's reference image, under the vehicle's lights.

- **The panel's own texture** (:func:`panel_texture`): the same panel at twice the template's
  resolution, with what a photograph taken on another day does not show: fouling speckle,
  scratches, and the light it was photographed in (a gradient and another gamma). The template
  stays the detector's reference image.
- **The vehicle's lights** (:class:`Lights`): a lamp beside the camera, along its axis, with a
  Gaussian beam; the surface's irradiance falls off with the beam's angle and the square of
  the range, and with the water's attenuation on the way out (the way back is the renderer's);
  the camera's auto exposure holds the panel's centre at the brightness it had.
- **Backscatter**: the veiling light brightens where the beam lights the water in front of the
  camera (a glow about the beam's axis), over a dimmer ambient veil.
- **Specular highlights** on the handles (polished steel): a Blinn-Phong glint along each
  bar's crest where its normal bisects the light and the view.
- **Marine snow**: particles in the water between 0.2 and 3 m, lit by the beam, drawn over
  the scene, fresh each frame.

Each part's values are in :class:`Lights` with their reasons (docs/model/realistic.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Lights:
    beam_sigma: float = math.radians(30.0)   # rad: the beam's Gaussian width (an LED lamp's
    #                                          60 deg beam, chosen)
    ambient: float = 0.6      # the veil's share of daylight left at the panel's depth (chosen)
    backscatter: float = 0.8  # the beam's share of the veil on its axis (chosen)
    glint_power: float = 30.0  # Blinn-Phong exponent of polished steel (chosen)
    glint: float = 0.9        # the glint's peak, of full scale
    snow: int = 150           # lit particles a frame between 0.2 and 3 m (chosen: the look of
    #                           coastal water under a vehicle's lights)
    snow_radius: float = 0.0015  # m: a particle's radius (marine snow is 0.5 mm and larger)
    snow_albedo: float = 0.6

    def beam(self, cos_angle) -> np.ndarray:
        """The beam's relative intensity at the angle whose cosine is given."""
        a = np.arccos(np.clip(cos_angle, -1.0, 1.0))
        return np.exp(-0.5 * (a / self.beam_sigma) ** 2)


def panel_texture(template: np.ndarray, seed: int = 0, scale: int = 2) -> np.ndarray:
    """The panel's own texture (H scale, W scale) uint8: the template's layout at ``scale``
    times its resolution, with fouling speckle, scratches, and another day's light (a
    gradient across the panel, gamma 0.85)."""
    H, W = template.shape
    rng = np.random.default_rng([31, int(seed)])
    big = cv2.resize(template, (W * scale, H * scale), interpolation=cv2.INTER_CUBIC)
    tex = big.astype(np.float32) / 255.0
    # fouling: a fine speckle of darker and lighter growth, blurred to a few pixels
    speck = rng.normal(0.0, 1.0, tex.shape).astype(np.float32)
    speck = cv2.GaussianBlur(speck, (0, 0), 1.2)
    tex = tex * (1.0 + 0.12 * speck)
    for _ in range(40):  # scratches: thin bright lines
        p = rng.uniform([0, 0], [W * scale, H * scale], (2, 2)).astype(int)
        cv2.line(tex, tuple(int(x) for x in p[0]), tuple(int(x) for x in p[1]),
                 float(rng.uniform(0.6, 0.9)), 1, cv2.LINE_AA)
    # another day's light: a gradient across the face, and the camera's other gamma
    yy, xx = np.mgrid[0:H * scale, 0:W * scale].astype(np.float32)
    grad = 0.85 + 0.3 * (xx / (W * scale)) * (1.0 - 0.5 * yy / (H * scale))
    tex = np.clip(tex * grad, 0.0, 1.0) ** 0.85
    return (255.0 * tex + 0.5).astype(np.uint8)


def light_field(lights: Lights, rays: np.ndarray, ray_norm: np.ndarray) -> np.ndarray:
    """The beam's relative intensity along each pixel's ray (H, W), float32: the lamp beside
    the camera, along its axis."""
    return lights.beam(rays[..., 2] / ray_norm).astype(np.float32)


def irradiance(lights: Lights, beam: np.ndarray, rng: np.ndarray, centre_range: float,
               c: float) -> np.ndarray:
    """The lit surface's brightness relative to the panel's centre (the auto exposure's
    target): the beam's angle, the range squared, the water on the way out."""
    d = np.maximum(rng, 0.05)
    return beam * (centre_range / d) ** 2 * np.exp(-c * (d - centre_range))


def glint_strength(lights: Lights, axis_C: np.ndarray, point_C: np.ndarray) -> float:
    """The highlight's strength on a bar of axis ``axis_C`` at ``point_C`` (camera frame):
    with the lamp at the camera the half vector is the view's, and the bar's best normal is
    the view's part across the axis; times the beam there."""
    d = float(np.linalg.norm(point_C))
    h = -np.asarray(point_C, float) / max(d, 1e-9)
    a = np.asarray(axis_C, float) / max(float(np.linalg.norm(axis_C)), 1e-9)
    across = math.sqrt(max(0.0, 1.0 - float(h @ a) ** 2))
    return float(lights.beam(-h[2])) * across ** lights.glint_power


def marine_snow(img: np.ndarray, cam, lights: Lights, beam: np.ndarray, centre_range: float,
                c, seed: int) -> None:
    """Lit particles into ``img`` (BGR uint8, in place): uniform in the view's volume from 0.2
    to 3 m, each a disc of its size at its range adding the lamp's light it scatters back
    (the beam there, the range squared, the water both ways)."""
    rng = np.random.default_rng([37, int(seed)])
    n = lights.snow
    z0, z1 = 0.2, 3.0
    z = (z0 ** 3 + rng.uniform(0.0, 1.0, n) * (z1 ** 3 - z0 ** 3)) ** (1.0 / 3.0)
    u = rng.uniform(0.0, cam.width, n)
    v = rng.uniform(0.0, cam.height, n)
    r_px = np.maximum(0.6, cam.fx * lights.snow_radius / z)
    ui = np.clip(u.astype(int), 0, int(cam.width) - 1)
    vi = np.clip(v.astype(int), 0, int(cam.height) - 1)
    lit = beam[vi, ui] * (centre_range / z) ** 2
    levels = np.minimum(255.0, 255.0 * lights.snow_albedo * lit[:, None] *
                        np.exp(-2.0 * np.outer(z, c))).tolist()
    centres = np.rint(np.column_stack([u, v]) * 16).astype(int).tolist()
    radii = np.rint(r_px * 16).astype(int).tolist()
    layer = np.zeros_like(img)
    for k in range(n):
        cv2.circle(layer, centres[k], radii[k], levels[k], -1, cv2.LINE_AA, shift=4)
    cv2.add(img, layer, dst=img)
