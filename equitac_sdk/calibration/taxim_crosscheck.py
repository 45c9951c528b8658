"""Cross-check: does the real-data calibration read Taxim-simulated presses correctly?

The rest of the SDK trains on Taxim frames, so the reconstructor must turn
simulated presses into the same normals as real ones. Taxim (JAX backend)
renders a ball press from its height map with the same GelSight calibration
the data pack comes from; the reconstructor (background: a rendered
no-contact frame) is then scored against the surface Taxim shaded. Needs the
`sim` extra (taxim, jax).
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.calibration.sphere import pixel_centres_full_res
from equitac_sdk.errors import MissingDependencyError
from equitac_sdk.reconstruction.gradients import angular_error_deg, gradients_to_normals

# (centre x, centre y) px at 480x640 and press depth mm: spread over the pad, shallow to deep.
DEFAULT_PRESSES = (((320, 240), 0.6), ((200, 160), 0.9), ((450, 300), 0.5), ((250, 330), 1.1),
                   ((420, 150), 0.8), ((330, 250), 1.2))


def make_taxim(sensor: str = "gelsight"):
    """A Taxim JAX renderer for a calibration shipped with taxim."""
    try:
        from taxim import CALIB_GELSIGHT, CALIB_GELSIGHT_MINI, Taxim
    except ImportError as exc:
        raise MissingDependencyError("the Taxim cross-check needs taxim and jax: pip install 'equitac-sdk[sim]'") \
            from exc
    folder = {"gelsight": CALIB_GELSIGHT, "gelsight_mini": CALIB_GELSIGHT_MINI}[sensor]
    return Taxim(calib_folder=folder, backend="jax")


def ball_height_map(hw_px, centre_xy_px, ball_radius_px: float, mm_per_px: float) -> np.ndarray:
    """Taxim height map (mm, distance from the gel's far side; smaller is closer) of a ball, lowest point 0."""
    x, y = pixel_centres_full_res(hw_px)
    r2 = (x - centre_xy_px[0]) ** 2 + (y - centre_xy_px[1]) ** 2
    rb = ball_radius_px
    return ((rb - np.sqrt(np.maximum(rb * rb - r2, 0.0))) * mm_per_px).astype(np.float32)


def render_to_uint8(image01) -> np.ndarray:
    """Taxim's (H, W, 3) RGB floats in [0, 1] -> uint8 RGB, as a camera would deliver."""
    return np.clip(np.rint(np.asarray(image01, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def taxim_deformed_gel(taxim, shifted_height_map):
    """Taxim's own deformed gel surface (mm, its height format) and its exact-contact mask, (H, W) each.

    This is the surface Taxim shades, so it is the ground truth of a rendered
    frame: inside the mask it is the object itself, around it Taxim blurs the
    gel. Taxim 1.4.1 keeps this step private (name-mangled); the sim extra pins
    that version.
    """
    import jax.numpy as jnp

    fn = getattr(taxim, "_TaximJax__compute_gel_pad_deformation", None)
    if fn is None:
        raise MissingDependencyError("this taxim version does not expose its gel deformation; the cross-check "
                                     "needs taxim==1.4.1 (pip install 'equitac-sdk[sim]')")
    gel, mask = fn(jnp.asarray(shifted_height_map, dtype=jnp.float32))
    return np.asarray(gel, dtype=np.float64), np.asarray(mask, dtype=bool)


def crosscheck(model_path, *, ball_radius_mm: float = 2.0, mm_per_px: float = 0.0295, presses=DEFAULT_PRESSES,
               with_shadow: bool = False, sensor: str = "gelsight", render_hw_px=(480, 640), progress=None) -> dict:
    """Render the presses with Taxim at render_hw_px, reconstruct them at that size, score them.

    Ground truth: the gradients of Taxim's deformed gel (taxim_deformed_gel).
    Scored inside Taxim's exact-contact mask, and inside the geometric contact
    disc of the ball with the gel's far plane (radius sqrt(R^2 - (R - d)^2),
    which includes the rim Taxim blurs). Each frame is also reconstructed with
    R and B swapped, which must be much worse if the colour order is right.
    mm_per_px is the pitch at 480x640 (scaled to render_hw_px); press centres
    are given at 480x640 and scaled too.
    Returns {"rgb": summary, "bgr_swapped": summary, "presses": [...]} (degrees).
    """
    from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor

    base = make_taxim(sensor)
    hw = tuple(int(v) for v in render_hw_px)
    scale = 480.0 / hw[0]
    pitch = mm_per_px * scale
    rb = ball_radius_mm / pitch
    far = np.full(hw, 5.0, dtype=np.float32)  # 5 mm away: no contact anywhere
    background = render_to_uint8(base.render(far, with_shadow=with_shadow))
    rec = OnnxNormalReconstructor(model_path, background=background)
    x, y = pixel_centres_full_res(hw)
    rows = []
    for k, (centre480, depth_mm) in enumerate(presses):
        centre = ((centre480[0] + 0.5) / scale - 0.5, (centre480[1] + 0.5) / scale - 0.5)
        hm = ball_height_map(hw, centre, rb, pitch)
        frame = render_to_uint8(base.render(hm, with_shadow=with_shadow, press_depth=float(depth_mm)))
        gel, exact = taxim_deformed_gel(base, hm - hm.min() - depth_mm)
        gy, gx = np.gradient(-gel / pitch)  # image gradients of the surface towards the camera, v down
        truth = gradients_to_normals(gx, gy)
        a_px = float(np.sqrt(rb ** 2 - (rb - depth_mm / pitch) ** 2))
        disc = np.hypot(x - centre[0], y - centre[1]) < a_px
        row = {"centre_xy_px": [float(c) for c in centre], "depth_mm": depth_mm, "contact_radius_px": a_px,
               "exact_contact_px": int(exact.sum())}
        for name, img, bg in (("rgb", frame, background),
                              ("bgr_swapped", np.ascontiguousarray(frame[..., ::-1]),
                               np.ascontiguousarray(background[..., ::-1]))):
            rec.set_background(bg)
            nmap = rec.reconstruct(img)
            err = angular_error_deg(nmap.normals, truth)
            row[f"{name}_contact_mean_deg"] = float(err[exact].mean()) if exact.any() else float("nan")
            row[f"{name}_disc_mean_deg"] = float(err[disc].mean())
            if name == "rgb":
                row["mask_recall"] = float(nmap.contact_mask[exact].mean()) if exact.any() else float("nan")
        rows.append(row)
        if progress is not None:
            progress(f"  taxim {hw[0]}x{hw[1]} press {k + 1}/{len(presses)}: depth {depth_mm} mm, error in contact "
                     f"{row['rgb_contact_mean_deg']:.2f} deg, in disc {row['rgb_disc_mean_deg']:.2f} deg "
                     f"(R/B swapped: {row['bgr_swapped_contact_mean_deg']:.2f}), mask recall {row['mask_recall']:.2f}")
    summary = {}
    for name in ("rgb", "bgr_swapped"):
        summary[name] = {f"{region}_mean_deg": float(np.nanmean([r[f"{name}_{region}_mean_deg"] for r in rows]))
                         for region in ("contact", "disc")}
    summary["rgb"]["mask_recall"] = float(np.nanmean([r["mask_recall"] for r in rows]))
    return {**summary, "with_shadow": with_shadow, "render_hw_px": list(hw), "presses": rows}
