"""A Kinect-like depth sensor's noise, so that perception and pose estimation meet depth as a real camera gives it.

Rendered depth is exact to the float; a structured-light sensor's is not, and code tuned on exact depth can fail
on a real one. :class:`DepthNoise` turns a rendered depth image into a plausible Kinect v1 image, in this order:

1. *Missing pixels at depth discontinuities*: a pixel whose depth differs from a 4-neighbour's (both seen) by more
   than ``edge_jump`` is lost with ``edge_drop_probability`` (the projector's shadow and mixed pixels at edges).
2. *Lateral noise*: every depth sample moves by a rounded Gaussian shift of ``lateral_sigma_px`` pixels in each
   image direction, so edges fray and move by a pixel or so.
3. *Axial noise*: Gaussian along the view with sigma_z(z) = a + b (z - c)^2, the fit of Nguyen, Izadi and Lovell,
   "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012 (Kinect v1:
   a = 0.0012 m, b = 0.0019 m^-1, c = 0.4 m; 1.2 mm at 0.4 m, 3.1 mm at 1.4 m).
4. *Random dropout* of ``dropout_probability`` of all pixels.
5. *Quantisation* (optional): the sensor measures disparity, so inverse depth is quantised in steps of
   ``quantisation_inverse_step`` (m^-1) and the depth step grows as step z^2 (Khoshelham and Elberink,
   "Accuracy and Resolution of Kinect Depth Data for Indoor Mapping Applications", Sensors 2012).

Missing depth is 0 (the frames' convention for "nothing seen" is 0 or inf; this model writes 0), and pixels that
are 0, inf or NaN on input stay missing: the lateral shift may move a hole's rim inward, never fill it. Every
draw comes from the Generator passed in, so a seed fixes the image. The settings are data: params.json's
"depth_noise" section (:class:`~affordkb.sim.params.DepthNoiseParams`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from affordkb.sim.params import DepthNoiseParams, default_params, load_params


class DepthNoise:
    """Applies a Kinect-like noise model to depth images; ``apply`` never changes its input."""

    def __init__(self, params: DepthNoiseParams) -> None:
        self.params = params

    @classmethod
    def from_settings(cls, path: Path | str | None = None) -> DepthNoise:
        """The model with the packaged settings (params.json's "depth_noise"), or those of another params file."""
        params = default_params() if path is None else load_params(path)
        return cls(params.depth_noise)

    def sigma(self, z: np.ndarray | float) -> np.ndarray | float:
        """The axial noise's standard deviation (m) at depth ``z`` (m)."""
        p = self.params
        return p.axial_a + p.axial_b * (np.asarray(z, dtype=np.float64) - p.axial_c) ** 2

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A noisy copy of ``depth`` ((H, W) metres, 0/inf/NaN where nothing was seen) as float32, 0 where missing."""
        p = self.params
        z = np.asarray(depth, dtype=np.float64)
        if z.ndim != 2:
            raise ValueError(f"depth must be an (H, W) image, got shape {z.shape}")
        seen_in = np.isfinite(z) & (z > 0)
        z = np.where(seen_in, z, 0.0)
        seen = seen_in & ~(discontinuities(z, seen_in, p.edge_jump) & (rng.random(z.shape) < p.edge_drop_probability))
        if p.lateral_sigma_px > 0:
            # A hole stays a hole (nothing came back from there); its rim frays inward, never outward.
            z, seen = _shift(z, seen, p.lateral_sigma_px, rng)
            seen &= seen_in
        # Absurd depths (a far plane at 1e200) overflow to inf and are dropped below, quietly.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            z = z + rng.standard_normal(z.shape) * self.sigma(z)
            seen &= rng.random(z.shape) >= p.dropout_probability
            if p.quantisation_inverse_step is not None:
                q = p.quantisation_inverse_step
                z = 1.0 / (q * np.rint(1.0 / (q * z)))
            out = z.astype(np.float32)
            # A pixel that noise or quantisation pushed to 0, below it or to inf is one the sensor did not see.
            seen &= np.isfinite(out) & (out > 0)
        out[~seen] = 0.0
        return out

def discontinuities(z: np.ndarray, seen: np.ndarray, jump: float) -> np.ndarray:
    """Pixels whose depth differs by more than ``jump`` from a seen 4-neighbour's (both sides of an edge)."""
    out = np.zeros(z.shape, dtype=bool)
    rows = seen[1:] & seen[:-1] & (np.abs(z[1:] - z[:-1]) > jump)
    cols = seen[:, 1:] & seen[:, :-1] & (np.abs(z[:, 1:] - z[:, :-1]) > jump)
    out[1:] |= rows
    out[:-1] |= rows
    out[:, 1:] |= cols
    out[:, :-1] |= cols
    return out


def _shift(z: np.ndarray, seen: np.ndarray, sigma_px: float, rng: np.random.Generator):
    """Each pixel takes the sample (and seen flag) of the pixel a rounded Gaussian shift away, within the image."""
    h, w = z.shape
    dv = np.rint(rng.normal(0.0, sigma_px, z.shape)).astype(np.intp)
    du = np.rint(rng.normal(0.0, sigma_px, z.shape)).astype(np.intp)
    v = np.clip(np.arange(h)[:, None] + dv, 0, h - 1)
    u = np.clip(np.arange(w)[None, :] + du, 0, w - 1)
    return z[v, u], seen[v, u]
