"""`equitac demo`: the end-to-end pipeline on the embedded default bundle.

Tactile frames of the demo object sit at random in-hand yaws (Taxim-rendered
from the real GelSight calibration when the simulation extra is installed,
otherwise the frames stored in the bundle). For each, a UR5 base chunk is
corrected at sensor rate, and the table shows the true in-hand yaw, the
estimate, its error, and where the object's yaw in the world ends up at the
end of the chunk without and with correction (0 = as in the demonstrations).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from equitac_sdk.geometry.so2 import wrap_to_half_pi


def register(subparsers):
    p = subparsers.add_parser("demo", help="end-to-end demo on the embedded default bundle")
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--frames", type=int, default=8, help="number of random in-hand yaws")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--source", choices=["auto", "render", "bundled"], default="auto",
                   help="render frames with Taxim, or use the frames stored in the bundle")
    p.add_argument("--steps", type=int, default=16, help="steps per base chunk")
    p.add_argument("--sensor-hz", type=float, default=60.0, help="simulated sensor rate (calls of correct())")
    p.add_argument("--control-hz", type=float, default=10.0, help="rate at which chunk steps are executed")
    p.add_argument("--png", default="out/demo.png", help="figure to write ('' to skip)")
    p.add_argument("--json", default=None, help="write the table as JSON")
    p.set_defaults(func=run)


def demo_frames(bundle_folder: Path, n: int, seed: int, source: str):
    """(frames (n, H, W, 3) uint8 RGB, true in-hand yaws (n,) rad, source name)."""
    why_bundled = ""
    if source in ("auto", "render"):
        try:  # the sim extra (taxim + jax); MissingDependencyError is an ImportError too
            from equitac_sdk.sim.dataset import random_yaw_set
            from equitac_sdk.sim.objects import DEMO_OBJECT

            s = random_yaw_set(DEMO_OBJECT, n=n, seed=seed)
        except ImportError:
            if source == "render":
                raise
            why_bundled = (" (the sim extra is not installed; with pip install 'equitac-sdk[sim]' "
                           "the demo renders new frames with Taxim)")
        else:
            return s.frames, s.yaws_rad, f"Taxim-rendered {DEMO_OBJECT}"
    data = np.load(bundle_folder / "demo_frames.npz")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(data["frames"]), size=min(n, len(data["frames"])), replace=False)
    return data["frames"][idx], data["yaws_rad"][idx], "frames stored in the bundle" + why_bundled


def base_chunk(kinematics, steps: int):
    """A UR5 chunk: a 10 cm straight stroke along world x with the tool pointing down."""
    from equitac_sdk.chunk import ActionChunk

    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    T0 = kinematics.forward_kinematics(q0)
    T = np.repeat(T0[None], steps, axis=0)
    T[:, 0, 3] += np.linspace(0.0, 0.10, steps)
    return ActionChunk.from_matrices(T, np.full(steps, 0.8)), q0


def run(args) -> int:
    from equitac_sdk.bench.report import print_table, write_json
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.correction.joint_space import correct_joint_chunk
    from equitac_sdk.errors import IKError
    from equitac_sdk.geometry.se3 import rot_z, yaw_of
    from equitac_sdk.kinematics import RobotKinematics
    from equitac_sdk.tactile import TactileFrame

    folder = Path(args.bundle) if args.bundle else DEFAULT_BUNDLE
    clock = SimulatedClock()
    corrector = load_bundle(folder, clock=clock)
    frames, yaws, source = demo_frames(folder, args.frames, args.seed, args.source)
    kin = RobotKinematics.ur5()
    chunk, q0 = base_chunk(kin, args.steps)
    print(f"equitac demo: bundle {folder.name} ({corrector.provenance.training.get('object', '?')}, "
          f"preset {corrector.provenance.training.get('preset', '?')}), {len(frames)} frames: {source}; "
          f"{args.steps}-step UR5 chunk at {args.control_hz:g} Hz, correct() at {args.sensor_hz:g} Hz")
    rows: list = []
    records: list = []
    last: Any = None  # (frame, in-hand yaw, result, executed poses) of the last frame
    R_base_end = chunk.T_world_tcp[-1, :3, :3]
    for frame_rgb, theta in zip(frames, yaws):
        corrector.reset()
        executed = []
        calls_per_step = max(1, int(round(args.sensor_hz / args.control_hz)))
        for k in range(len(chunk)):  # correct() at sensor rate on the steps not yet executed
            for _ in range(calls_per_step):
                clock.advance(1.0 / args.sensor_hz)
                result = corrector.correct(chunk[k:], TactileFrame(frame_rgb, clock()))
            executed.append(result.chunk.T_world_tcp[0])
        # The object's orientation relative to where the demonstrations had it (TCP frame of the
        # base chunk's last pose): R_base^T R_executed Rz(in-hand yaw); its yaw about TCP z.
        R_err = R_base_end.T @ executed[-1][:3, :3] @ rot_z(theta)
        without = float(np.degrees(wrap_to_half_pi(theta)))
        with_corr = float(np.degrees(wrap_to_half_pi(yaw_of(R_err))))
        est = result.alpha_t_rad
        err = float(np.degrees(wrap_to_half_pi(est - (-theta)))) if est is not None else float("nan")
        rows.append([f"{math.degrees(theta):+.1f}", f"{math.degrees(est):+.1f}" if est is not None else "-",
                     f"{abs(err):.1f}", f"{without:+.1f}", f"{with_corr:+.1f}", result.status.value])
        records.append(dict(true_in_hand_yaw_deg=math.degrees(theta),
                            alpha_t_deg=None if est is None else math.degrees(est), abs_error_deg=abs(err),
                            object_world_yaw_without_deg=without, object_world_yaw_with_deg=with_corr,
                            status=result.status.value))
        last = (frame_rgb, theta, result, np.stack(executed))
    print_table("per frame (deg); object yaw = error of the object's yaw in the world at the end of the chunk",
                ["in-hand yaw", "alpha_t", "|error|", "object w/o corr.", "object with corr.", "status"], rows)
    errs = np.array([r["abs_error_deg"] for r in records])
    w_o = np.abs([r["object_world_yaw_without_deg"] for r in records])
    w_c = np.abs([r["object_world_yaw_with_deg"] for r in records])
    print(f"\nmean |alpha_t error| {np.nanmean(errs):.2f} deg; mean |object yaw error| at chunk end: "
          f"{w_o.mean():.2f} deg without, {w_c.mean():.2f} deg with correction")
    try:
        jr = correct_joint_chunk(corrector, kin, chunk.to_joint_positions(kin, q0)[0], TactileFrame(last[0], clock()),
                                 q0)
        joint_line = jr.message
    except IKError as exc:  # the joint-space safety rules refused the corrected chunk: shown, not a crash
        joint_line = f"refused: {exc}"
    print(f"joint-space path (FK -> correct -> IK) on the last frame: {joint_line}")
    write_json(args.json, {"frames": records, "mean_abs_error_deg": float(np.nanmean(errs))})
    if args.png:
        try:
            from equitac_sdk.plots import plot_demo
        except ImportError as exc:
            print(f"no PNG written ({exc}); install matplotlib")
        else:
            normal_map = corrector.reconstructor.reconstruct(last[0])
            plot_demo(args.png, last[0], normal_map, last[1], last[2], chunk, last[3])
            print(f"wrote {args.png}")
    return 0


class SimulatedClock:
    """Monotonic seconds advanced by the demo, so sensor-rate limits act as at 60 Hz."""

    def __init__(self, start_s: float = 0.0):
        self.t = start_s

    def advance(self, dt_s: float) -> None:
        self.t += dt_s

    def __call__(self) -> float:
        return self.t
