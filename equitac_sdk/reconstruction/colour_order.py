"""Is a frame RGB, as the SDK expects, or BGR, as OpenCV delivers it?

A GelSight-style gel is lit by coloured LEDs from different sides, so its
no-contact background has a strong spatial colour pattern (red on one side,
blue on the other). A frame in the other channel order differs from that
background everywhere, while the same frame with R and B swapped matches it
outside the contact. Comparing the two distances on a coarse pixel grid
(~1/16 of the pixels) costs a few microseconds and catches the swap before
a wrong normal map is estimated.
"""
from __future__ import annotations

import cv2
import numpy as np

from equitac_sdk.errors import ColourOrderError

SAMPLE_STRIDE_PX = 4
MIN_DISTANCE_RGB_LEVELS = 6.0   # below this the frame matches the background as it is
SWAP_RATIO = 0.5                # swapped must be at least this much closer to call it BGR


def strided_backgrounds(background_hwc: np.ndarray, stride: int = SAMPLE_STRIDE_PX) -> tuple[np.ndarray, np.ndarray]:
    """(grid, grid with R and B swapped) of the background, float32, contiguous, read-only.

    Built once per background and size (the reconstructor keeps them with its per-size constants):
    comparing the swapped frame with the background equals comparing the frame with the swapped background.
    """
    grid = np.ascontiguousarray(background_hwc[::stride, ::stride], dtype=np.float32)
    swapped = np.ascontiguousarray(grid[..., ::-1])
    for a in (grid, swapped):
        a.setflags(write=False)
    return grid, swapped


def colour_order_distances(frame_hwc: np.ndarray, background_hwc: np.ndarray,
                           stride: int = SAMPLE_STRIDE_PX,
                           strided: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[float, float]:
    """(mean |frame - bg|, mean |frame with R, B swapped - bg|) in uint8 levels on a strided grid.

    frame_hwc: (H, W, 3) uint8; background_hwc: (H, W, 3) float32 at the same size.
    strided: strided_backgrounds(background_hwc, stride) if already built (then background_hwc is not read).
    """
    grid, swapped = strided if strided is not None else strided_backgrounds(background_hwc, stride)
    f = frame_hwc[::stride, ::stride].astype(np.float32)
    n = float(f.size)
    return float(cv2.norm(f, grid, cv2.NORM_L1)) / n, float(cv2.norm(f, swapped, cv2.NORM_L1)) / n


def check_colour_order(frame_hwc: np.ndarray, background_hwc: np.ndarray,
                       strided: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Raise ColourOrderError when the frame looks like BGR against an RGB background (strided: see above)."""
    as_is, swapped = colour_order_distances(frame_hwc, background_hwc, strided=strided)
    if as_is > MIN_DISTANCE_RGB_LEVELS and swapped < SWAP_RATIO * as_is:
        raise ColourOrderError(
            f"the tactile frame looks like BGR: it differs from the background by {as_is:.1f} levels as given and "
            f"by {swapped:.1f} with R and B swapped; expected RGB (convert OpenCV frames with "
            "TactileFrame.from_bgr or cv2.cvtColor(img, cv2.COLOR_BGR2RGB)), or pass check_colour_order=False "
            "to the reconstructor for a sensor whose background has no colour pattern")
