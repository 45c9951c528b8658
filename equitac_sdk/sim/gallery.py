"""Picture of every registered object: height map, Taxim frames, ground-truth normals.

    python -m equitac_sdk.sim.gallery --out docs/img/objects.png

One row per object (objects.OBJECTS), on the centred square crop of the
240x320 GelSight grid: the height map at yaw 0 (mm), the Taxim frame at
yaw 0 and at yaw 60 deg (each re-rendered from the turned geometry), and
the ground-truth normals at yaw 0 shown as RGB = (n + 1) / 2. Needs
matplotlib and the sim extra (taxim, jax).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from equitac_sdk.errors import MissingDependencyError
from equitac_sdk.sim.objects import OBJECTS, sample_height_map

GALLERY_YAW_RAD = math.radians(60.0)


def render_gallery(out_path, renderer=None, dpi: int = 72) -> Path:
    """Render the gallery PNG to out_path; returns the path. Prints progress to stderr."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise MissingDependencyError("the gallery needs matplotlib (pip install 'equitac-sdk[dev]')") from exc
    from equitac_sdk.sim.renderer import TaximRenderer

    r = renderer or TaximRenderer()
    rs, cs = r.out_grid.crop_slices()
    names = list(OBJECTS)
    fig, axes = plt.subplots(len(names), 4, figsize=(8.0, 2.1 * len(names)), squeeze=False)
    titles = ("height map h (mm), yaw 0", "Taxim frame, yaw 0", "Taxim frame, yaw 60 deg", "GT normals, yaw 0")
    t0 = time.perf_counter()
    for row, name in enumerate(names):
        spec = OBJECTS[name]
        hm = sample_height_map(spec, r.out_grid, 0.0)[rs, cs]
        f0, n0 = r.render_object(spec, 0.0)
        f60, _ = r.render_object(spec, GALLERY_YAW_RAD)
        panels = (hm, f0[rs, cs], f60[rs, cs], (0.5 * (n0.normals[rs, cs] + 1.0)).clip(0, 1))
        for col, img in enumerate(panels):
            ax = axes[row, col]
            if col == 0:
                im = ax.imshow(img, cmap="viridis")
                fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02)
                ax.set_ylabel(name)
            else:
                ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(titles[col], fontsize=8)
        print(f"[equitac sim] gallery: {row + 1}/{len(names)} objects, {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    fig.tight_layout()
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/objects.png", help="PNG to write (default: %(default)s)")
    ap.add_argument("--dpi", type=int, default=72)
    args = ap.parse_args(argv)
    path = render_gallery(args.out, dpi=args.dpi)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
