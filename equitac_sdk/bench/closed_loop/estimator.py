"""EquiTac's corrector per task: canonical frames -> `equitac train-estimator` -> bundle -> TactileCorrector.

What a user does on a real robot, step for step: capture a few frames of
the object in the demonstrations' grasp (here: Taxim renders at hinge 0 with
small contact offsets, equitac_sdk.sim.closed_loop.tactile_cache.canonical_frames)
and the sensor's no-contact frame, train the estimator with the public CLI
(in-process, the same argv a shell would pass), bundle it with the shipped
normal reconstructor and load it with TactileCorrector.from_bundle.

Normal-map input ("normals"): the frames are turned into normal maps by the
bundle's own reconstructor (the simulated sensor's background and contact
threshold, as `equitac make-bundle` does) and given to the CLI as .npy files,
so training and run time see the same normals. RGB input ("rgb", Table IV):
the PNG frames go to `train-estimator --input rgb`, and the corrector uses
the RGB-carrying stages (equitac_sdk.estimation.rgb_input).

The protocol fixes what is trained (its frames, its schedule; the quick run
trains deliberately small models, ~15 deg off) and measures each bundle
itself (evaluate_bundle, on the env's own frames), so the command is given
`--holdout-frames 0` (every canonical frame trains, as the protocol says) and
`--write-even-if-inaccurate` (the CLI's accuracy gate is for users; here the
measured error is a result, reported, not a reason to stop). The CLI's checks
of the frames themselves (contact by the runtime's rule, duplicates) still run.
"""
from __future__ import annotations

import contextlib
import io
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from equitac_sdk.errors import EquitacError


@dataclass(frozen=True)
class TaskBundle:
    """A trained corrector bundle for one task's held object."""

    folder: Path
    input_kind: str
    object_name: str  # held objects, "+"-joined (Straw: two straws, frames of each)
    n_frames: int
    train_s: float
    command: str
    eval_mean_error_deg: float


def _reconstructor(background, reconstruct_hw_px):
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS

    path = default_reconstructor_path()
    contact = OnnxNormalReconstructor(path).contact_config.model_copy(
        update={"threshold_rgb_levels": SIM_CONTACT_THRESHOLD_RGB_LEVELS})
    hw = tuple(reconstruct_hw_px) if reconstruct_hw_px is not None else None
    if hw is not None and hw == tuple(background.shape[:2]):
        hw = None
    return OnnxNormalReconstructor(path, background=background, contact_config=contact, output_hw_px=hw), path


def build_task_bundle(object_names, out_dir, cfg, seed: int, input_kind: str = "normals", progress=print,
                      eval_frames: int = 24, grasp_offset_m=(0.0, 0.0)) -> TaskBundle:
    """Train and bundle the estimator for a task's held object(s); cfg: protocol.EstimatorTraining.

    object_names: the objects the task's gripper may hold (canonical_frames
    frames of each, all labelled 0: the demonstrations' grasp). The accuracy
    check uses the env's own tactile cache at random hinge angles in [-60, 60] deg. grasp_offset_m: the task's
    grasp point on the pad (Task.grasp_offset_m): every frame, canonical, slid and checked, is taken there.
    """
    from equitac_sdk.sim.closed_loop.tactile_cache import canonical_frames, load_or_build

    names = [object_names] if isinstance(object_names, str) else list(object_names)
    grasp_mm = np.asarray(grasp_offset_m, dtype=np.float64) * 1e3
    caches = [load_or_build(name, progress=False, grasp_offset_mm=tuple(grasp_mm)) for name in names]
    frames = np.concatenate([canonical_frames(name, n=cfg.canonical_frames, seed=seed, grasp_offset_mm=grasp_mm)
                             for name in names])
    slid = [slid_canonical_frames(c, cfg.slid_frames, seed) for c in caches] if cfg.slid_frames else []
    rng = np.random.default_rng([seed, 99])
    thetas, tests = [], []
    for c in caches:
        for theta in rng.uniform(-np.pi / 3, np.pi / 3, eval_frames):
            thetas.append(theta)
            tests.append(c.frame(theta, rng))
    return bundle_from_frames(frames, np.asarray(caches[0].background), "+".join(names), out_dir, cfg, seed,
                              input_kind, progress, np.stack(tests), np.array(thetas),
                              slid_frames=np.concatenate(slid) if slid else None)


def slid_canonical_frames(cache, n: int, seed: int) -> np.ndarray:
    """(n, H, W, 3) uint8: the object at hinge 0 slid 1.5-5 mm along the pad from its grasp point (the cache's) in
    random directions (Taxim renders, the grip's force held): what a user captures by placing the object at
    several places in the grasp."""
    rng = np.random.default_rng([seed, 7])
    out = []
    for _ in range(int(n)):
        r, a = rng.uniform(1.5, 5.0), rng.uniform(-np.pi, np.pi)
        out.append(cache.slid_frame(0.0, (r * np.cos(a), r * np.sin(a))))
    return np.stack(out)


def bundle_from_frames(frames, background, object_name: str, out_dir, cfg, seed: int, input_kind: str,
                       progress, test_frames, test_yaws_rad, slid_frames=None) -> TaskBundle:
    """Canonical frames (n, H, W, 3) uint8 + no-contact frame -> CLI training -> bundle, checked on test frames.

    test_frames (k, H, W, 3) uint8 at in-hand yaws test_yaws_rad (k,): the check is
    mean |alpha_t + yaw| (deg, double-angle period) through the corrector's stages.
    """
    import cv2

    from equitac_sdk.bundle import BundleManifest, write_bundle
    from equitac_sdk.cli import main as equitac_main
    from equitac_sdk.correction.config import CorrectorConfig

    out = Path(out_dir)
    frames_dir = out / f"frames_{input_kind}"
    frames_dir.mkdir(parents=True, exist_ok=True)
    reconstructor, rec_path = _reconstructor(background, cfg.reconstruct_hw_px)
    named = [(f"canonical_{i}", f) for i, f in enumerate(frames)]
    named += [(f"slid_{i}", f) for i, f in enumerate(() if slid_frames is None else slid_frames)]
    for name, f in named:  # (the slip stage registers against the canonical_* maps only)
        if input_kind == "normals":
            np.save(frames_dir / f"{name}.npy", reconstructor.reconstruct(f).normals.astype(np.float32))
        else:
            cv2.imwrite(str(frames_dir / f"{name}.png"), np.ascontiguousarray(f[..., ::-1]))
    est_path = out / f"estimator_{input_kind}.onnx"
    argv = ["train-estimator", "--frames", str(frames_dir), "--out", str(est_path), "--object", object_name,
            "--preset", cfg.preset, "--seed", str(seed), "--epochs", str(cfg.epochs),
            "--steps-per-epoch", str(cfg.steps_per_epoch), "--batch-size", str(cfg.batch_size),
            "--lr", repr(cfg.lr), "--threads", "1", "--holdout-frames", "0", "--write-even-if-inaccurate"]
    if input_kind == "rgb":
        argv += ["--input", "rgb"]
    if cfg.max_shift_px is not None:
        argv += ["--max-shift-px", str(cfg.max_shift_px)]
    command = "equitac " + " ".join(shlex.quote(a) for a in argv)
    progress(f"  {command}")
    t0 = time.perf_counter()
    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        rc = equitac_main(argv)
    train_s = time.perf_counter() - t0
    if rc != 0:
        raise EquitacError(f"{command} failed (exit {rc}):\n{log.getvalue()[-2000:]}")
    last = [line for line in log.getvalue().splitlines() if line.strip()]
    progress(f"  {last[-1] if last else 'trained'}")
    manifest = BundleManifest(
        name=f"{object_name}-{input_kind}-{cfg.preset}", frame_hw_px=tuple(background.shape[:2]),
        reconstruct_hw_px=reconstructor.output_hw_px, contact_mask=reconstructor.contact_config,
        corrector=CorrectorConfig(),
        training={"object": object_name, "input": input_kind, "canonical_frames": int(len(frames)),
                  "slid_frames": 0 if slid_frames is None else int(len(slid_frames)),
                  "command": command, "seed": seed, "train_seconds": train_s,
                  "sim": "Taxim (JAX), real GelSight calibration, hinge 0 (closed-loop tactile cache)"})
    folder = write_bundle(out / f"bundle_{input_kind}", manifest, rec_path, est_path, background=background)
    bundle = TaskBundle(folder, input_kind, object_name, int(len(frames)), train_s, command, float("nan"))
    err = evaluate_bundle(bundle, test_frames, test_yaws_rad)
    progress(f"  {object_name} {input_kind} estimator: mean |alpha_t + yaw| {err:.2f} deg on {len(test_frames)} "
             "frames at random in-hand yaws")
    return TaskBundle(folder, input_kind, object_name, int(len(frames)), train_s, command, err)


def load_corrector(bundle: TaskBundle, clock, **overrides):
    """TactileCorrector of a TaskBundle on the given clock (RGB bundles get the RGB-carrying stages)."""
    from equitac_sdk.correction.corrector import TactileCorrector
    from equitac_sdk.estimation.rgb_input import RgbCarryingReconstructor, RgbYawEstimator

    corrector = TactileCorrector.from_bundle(bundle.folder, clock=clock, **overrides)
    if bundle.input_kind == "normals":
        return corrector
    return TactileCorrector(RgbCarryingReconstructor(corrector.reconstructor), RgbYawEstimator(corrector.estimator),
                            corrector.config, clock=clock, provenance=corrector.provenance)


def evaluate_bundle(bundle: TaskBundle, frames, yaws_rad) -> float:
    """Mean |alpha_t + yaw| (deg, double-angle period) of the bundle's stages over frames at yaws_rad."""
    from equitac_sdk.geometry.so2 import wrap_to_half_pi

    corrector = load_corrector(bundle, lambda: 0.0)
    errs = [abs(float(wrap_to_half_pi(corrector.estimator.estimate(corrector.reconstructor.reconstruct(f)).alpha_t_rad
                                      + theta))) for f, theta in zip(frames, yaws_rad)]
    return float(np.degrees(np.mean(errs)))
