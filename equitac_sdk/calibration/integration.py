"""Height from gradients (Frankot-Chellappa) and a sphere fit to the height.

Used to check a reconstruction against geometry it never saw as such: the
press depth and ball radius come out of integrating the predicted gradients,
while training only ever compared slopes.
"""
from __future__ import annotations

import numpy as np


def frankot_chellappa(gx, gy, pad_px: int = 32) -> np.ndarray:
    """Integrate (H, W) image gradients (dz/du, dz/dv with v down) to a height map (H, W) float64.

    Projects the gradient field onto the nearest integrable one in the Fourier
    domain (Frankot & Chellappa 1988). Heights are in px (multiply by mm/px),
    defined up to a constant (zero mean). The field is zero-padded by pad_px so
    the FFT's periodic wrap does not couple opposite borders.
    """
    gx = np.pad(np.asarray(gx, dtype=np.float64), pad_px)
    gy = np.pad(np.asarray(gy, dtype=np.float64), pad_px)
    h, w = gx.shape
    wx = 2.0 * np.pi * np.fft.fftfreq(w)[None, :]
    wy = 2.0 * np.pi * np.fft.fftfreq(h)[:, None]
    denom = wx * wx + wy * wy
    denom[0, 0] = 1.0
    z = (-1j * wx * np.fft.fft2(gx) - 1j * wy * np.fft.fft2(gy)) / denom
    z[0, 0] = 0.0
    height = np.real(np.fft.ifft2(z))
    return height[pad_px:h - pad_px, pad_px:w - pad_px]


def fit_sphere(x, y, z) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points (x, y, z) (any one unit) -> (centre (3,), radius).

    Linear in (cx, cy, cz, k): x^2 + y^2 + z^2 = 2 cx x + 2 cy y + 2 cz z + k.
    """
    x, y, z = (np.asarray(v, dtype=np.float64).ravel() for v in (x, y, z))
    a = np.stack([2 * x, 2 * y, 2 * z, np.ones_like(x)], axis=1)
    s = np.linalg.lstsq(a, x * x + y * y + z * z, rcond=None)[0]
    c = s[:3]
    return c, float(np.sqrt(max(s[3] + c @ c, 0.0)))
