"""Held-out evaluation of an exported reconstructor, as `equitac calibrate` and `equitac bench normals` run it.

The model's metadata names the presses it was not trained on and the circles
its ground truth used; this module re-opens the ONNX file with the runtime
reconstructor and scores exactly those presses.
"""
from __future__ import annotations

from equitac_sdk.calibration.evaluation import evaluate_press, summarise
from equitac_sdk.errors import CalibrationError
from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor


def holdout_circles(reconstructor, press_set, circles: str = "trained"):
    """(indices, centres (N, 2), radii (N,), source) of the model's held-out presses.

    circles="trained" (default): the circles the model was trained on, so the
    score measures the model and not a disagreement between two circle sets:
    the press set's labels for a model trained on labels, the circles stored
    with the calibration for one trained on detected circles (a pack's labels
    may be wrong; detection replaced them). circles="labels": the press set's
    labels whatever the model was trained on (a comparison, named as such).
    source is "labels" or "detected". CalibrationError if the model names no
    held-out presses or the press set is not the one it was calibrated on.
    """
    import numpy as np

    cal = reconstructor.metadata.get("calibration", {})
    idx = list(cal.get("holdout_indices", []))
    if not idx:
        raise CalibrationError("the model was calibrated without held-out presses; nothing to evaluate")
    if cal.get("presses") != len(press_set) or max(idx) >= len(press_set):
        raise CalibrationError(f"the model was calibrated on {cal.get('presses')} presses; this press set has "
                               f"{len(press_set)} (not the same recording)")
    if circles not in ("trained", "labels"):
        raise CalibrationError(f"circles is {circles!r}; expected 'trained' or 'labels'")
    trained = cal.get("circle_source", "labels" if press_set.has_labels else "detected")
    if circles == "labels" or trained == "labels":
        if not press_set.has_labels:
            raise CalibrationError("the press set has no labelled circles to score against; expected a data pack "
                                   "with touch_center / touch_radius, or circles='trained'")
        return idx, press_set.centres_xy_px, press_set.radii_px, "labels"
    return idx, np.asarray(cal["centres_xy_px"], float), np.asarray(cal["radii_px"], float), "detected"


def evaluate_holdout(model_path, press_set, output_hws=((480, 640), (240, 320)), indices=None,
                     circles: str = "trained"):
    """{output size "HxW": {"summary": {...}, "presses": [{...}, ...], "circles": source}} for the held-out presses.

    circles: which circles are the ground truth (holdout_circles); "trained" by default.
    """
    out = {}
    for hw in output_hws:
        rec = OnnxNormalReconstructor(model_path, background=press_set.background, output_hw_px=hw)
        idx, centres, radii, source = holdout_circles(rec, press_set, circles)
        if indices is not None:
            idx = list(indices)
        rows = []
        for i in idx:
            row = evaluate_press(rec, press_set.images[i], centres[i], float(radii[i]), press_set.ball_radius_px,
                                 press_set.mm_per_px, hw)
            row["press"] = int(i)
            rows.append(row)
        out[f"{hw[0]}x{hw[1]}"] = {"summary": summarise(rows), "presses": rows, "circles": source}
    return out


def cross_validate(press_set, config, folds: int = 6, output_hw_px=(240, 320), progress=print) -> dict:
    """k-fold cross-validation over whole presses: every press is scored once by a model that never saw it.

    Fold f holds out the presses i with i % folds == f, trains with `config`,
    exports to ONNX (a temporary file) and scores its held-out presses with the
    runtime reconstructor. Returns {"summary": {...}, "presses": [...], "folds": k}.
    Slow (k trainings): for benchmarks and docs, not tests.
    """
    import tempfile
    from pathlib import Path

    from equitac_sdk.calibration.pipeline import calibrate

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for f in range(folds):
            held = [i for i in range(len(press_set)) if i % folds == f]
            if progress is not None:
                progress(f"fold {f + 1}/{folds}: holding out {held}")
            last_epoch = f"{config.epochs}/{config.epochs}"

            def quiet(line, last_epoch=last_epoch):  # only the final epoch line of each fold
                if progress is not None and line.lstrip().startswith("epoch") and last_epoch in line:
                    progress(line)

            result = calibrate(press_set, config, holdout=held, progress=quiet)
            path = result.save_onnx(Path(tmp) / f"fold{f}.onnx")
            rec = OnnxNormalReconstructor(path, background=press_set.background, output_hw_px=output_hw_px)
            for i in result.holdout_indices:
                row = evaluate_press(rec, press_set.images[i], result.centres_xy_px[i], float(result.radii_px[i]),
                                     press_set.ball_radius_px, press_set.mm_per_px, output_hw_px)
                row["press"], row["fold"] = int(i), f
                rows.append(row)
    rows.sort(key=lambda r: r["press"])
    return {"summary": summarise(rows), "presses": rows, "folds": folds}
