"""Where the time of a wrapped LeRobot select_action goes (run in .venv-lerobot, see `make test-lerobot`).

    .venv-lerobot/bin/python experiments/profile_lerobot_select_action.py [--policy act] [--calls 40]

Times, in one process and one run (so the ratios hold even on a loaded machine):
the base policy's select_action alone; the wrapper without contact; the wrapper
with contact, with new pixels on every call and with the same pixels (a sensor
slower than the control loop), each with the per-frame memo off and on
(LeRobotAdapterConfig.reuse_unchanged_frames); and the corrector's stages
(reconstruct, estimate, correct) alone on the same frame.
"""
from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("lerobot_policy_example", ROOT / "examples" / "lerobot_policy.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def per_call_ms(fn, calls: int) -> list[float]:
    out = []
    for i in range(calls):
        torch.manual_seed(i)
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def summary(ms: list[float]) -> dict:
    return {"median_ms": round(statistics.median(ms), 2), "mean_ms": round(statistics.fmean(ms), 2),
            "max_ms": round(max(ms), 2), "calls": len(ms)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", choices=["act", "diffusion"], default="act")
    ap.add_argument("--calls", type=int, default=40)
    ap.add_argument("--torch-threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)

    from equitac_sdk import ActionChunk, TactileCorrector, TactileFrame
    from equitac_sdk.adapters.action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy, LeRobotAdapterConfig
    from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
    from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
    from equitac_sdk.sim import DEMO_OBJECT

    ex = _example()
    base, batch = ex.build_policy(args.policy)
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sim = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw, "yaw_grid_rad": 0.0})
    contact, background = sim.render_clean(yaw_rad=math.radians(20.0)), sim.render_clean(contact=False)
    results: dict[str, dict] = {"torch_threads": torch.get_num_threads(), "policy": args.policy}

    with torch.no_grad():
        twin = copy.deepcopy(base)
        twin.reset()
        results["base select_action"] = summary(per_call_ms(lambda: twin.select_action(dict(batch)), args.calls))

        def wrapped(images, memo: bool):
            """The wrapper over a copy of the base; its sensor cycles through `images`, a new TactileFrame per call."""
            corrector = TactileCorrector.from_bundle()
            corrector.reconstructor.set_background(background)
            state = {"k": 0}

            def source():
                state["k"] += 1
                return TactileFrame(images[state["k"] % len(images)])

            policy = EquitacLeRobotPolicy(copy.deepcopy(base), corrector,
                                          LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde(),
                                                               reuse_unchanged_frames=memo),
                                          frame_source=source)
            policy.reset()
            return policy

        moved = np.roll(contact, 1, axis=1)  # a second contact frame: the object 1 px further
        rows = [("wrapper, no contact", [background], False),
                ("wrapper, contact, new pixels every call, memo off", [contact, moved], False),
                ("wrapper, contact, new pixels every call, memo on", [contact, moved], True),
                ("wrapper, contact, same pixels (sensor slower than loop), memo off", [contact], False),
                ("wrapper, contact, same pixels (sensor slower than loop), memo on", [contact], True)]
        for label, images, memo in rows:
            p = wrapped(images, memo)
            results[label] = summary(per_call_ms(lambda: p.select_action(dict(batch)), args.calls))

        corrector = TactileCorrector.from_bundle()
        corrector.reconstructor.set_background(background)
        frame = TactileFrame(contact)
        normal_map = corrector.reconstructor.reconstruct(contact)
        chunk = ActionChunk.from_pos_axis_angle(batch["observation.state"][:, :6].double().numpy())
        results["reconstruct"] = summary(per_call_ms(lambda: corrector.reconstructor.reconstruct(contact), args.calls))
        results["estimate"] = summary(per_call_ms(lambda: corrector.estimator.estimate(normal_map), args.calls))
        results["correct (1-step chunk)"] = summary(
            per_call_ms(lambda: corrector.correct(chunk, TactileFrame(contact)), args.calls))
    width = max(len(k) for k in results)
    print(f"{args.policy}: select_action per call, torch threads {results['torch_threads']}, {args.calls} calls")
    for k, v in results.items():
        if isinstance(v, dict):
            print(f"  {k:<{width}}  median {v['median_ms']:7.2f} ms   mean {v['mean_ms']:7.2f} ms   max {v['max_ms']:7.2f} ms")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
