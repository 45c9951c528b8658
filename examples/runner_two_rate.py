"""The two-rate loop: a flow-matching base policy at 5 Hz, tactile correction at 60 Hz, in two threads.

    python examples/runner_two_rate.py                 # 4 s run, prints deadlines and latency percentiles
    python examples/runner_two_rate.py --duration 10

Base policy: the reference flow-matching policy, trained here for a few
seconds on the draw-a-rectangle demonstrations (--train-steps), asked for a
chunk every 0.2 s. Sensor: the Taxim-simulated GelSight at 60 Hz holding the
demo object at +20 deg; halfway through, a "poke" turns it to -15 deg in the
hand. Every frame, the runner corrects the not-yet-executed rest of the
newest chunk and hands it to the sink (here: a stand-in robot that keeps the
last command). The run stops by itself after --duration.
"""
from __future__ import annotations

import argparse
import math
import threading

import numpy as np
import torch

from equitac_sdk import TactileCorrector
from equitac_sdk.adapters.action_layout import ActionLayout, ActionLayoutConfig
from equitac_sdk.adapters.flow_matching import FlowMatchingConfig, make_draw_demonstrations, train_flow_matching
from equitac_sdk.adapters.flow_matching.training import observation_batch
from equitac_sdk.adapters.runner import RunnerConfig, TwoRateRunner
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.sim import DEMO_OBJECT


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=4.0, help="s")
    ap.add_argument("--chunk-rate-hz", type=float, default=5.0)
    ap.add_argument("--sensor-rate-hz", type=float, default=60.0)
    ap.add_argument("--train-steps", type=int, default=1500)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)

    demos = make_draw_demonstrations(10)
    policy, rep = train_flow_matching(demos, FlowMatchingConfig(training_steps=args.train_steps))
    print(f"base policy: flow matching, trained {rep.steps} steps in {rep.wall_s:.1f} s (loss {rep.final_loss:.3f})")
    layout = ActionLayout(ActionLayoutConfig.ur_rtde())
    t = {"step": 10}

    def chunk_fn():
        """The base policy on the newest observation -> ActionChunk (uncorrected)."""
        state = demos.state(0, min(t["step"], demos.n_steps - 2))
        t["step"] += policy.config.n_action_steps
        actions = policy.predict_action_chunk(observation_batch(demos, np.array([0]), state[None], policy.config))
        return layout.to_chunk(actions[0])

    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sensor = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw,
                                    "rate_hz": args.sensor_rate_hz, "initial_yaw_rad": math.radians(20.0)})
    corrector = TactileCorrector.from_bundle()
    sent = {}
    cfg = RunnerConfig(chunk_rate_hz=args.chunk_rate_hz, sensor_rate_hz=args.sensor_rate_hz, duration_s=args.duration)
    with sensor:
        # nothing on the gel: this sensor's own background for the reconstructor
        corrector.reconstructor.set_background(sensor.capture_background_now())
        sensor.prerender([math.radians(20.0), math.radians(-15.0)])
        sensor.read(1.0), sensor.read(1.0)
        runner = TwoRateRunner(chunk_fn, sensor, corrector, sink=lambda r: sent.update(last=r), config=cfg)
        poke = threading.Timer(args.duration / 2, lambda: sensor.set_in_hand_yaw(math.radians(-15.0)))
        poke.start()
        alpha_before = {}
        mid = threading.Timer(args.duration / 2 - 0.01, lambda: alpha_before.update(a=corrector.alpha_rad))
        mid.start()
        report = runner.run()
        poke.cancel()
        mid.cancel()
    print(f"two-rate run: chunks at {cfg.chunk_rate_hz:g} Hz, simulated sensor at {cfg.sensor_rate_hz:g} Hz")
    print(report.format())
    c, k = report.corrections, report.chunks
    print(f"missed deadlines: corrections {c.missed}/{c.count}, chunks {k.missed}/{k.count}; correction latency "
          f"p50 {c.p50_ms:.2f} ms, p90 {c.p90_ms:.2f} ms, p99 {c.p99_ms:.2f} ms "
          f"(correct() itself p50 {report.correction_compute.p50_ms:.2f} ms)")
    if "a" in alpha_before:
        print(f"object at +20 deg: alpha {math.degrees(alpha_before['a']):+.1f} deg before the poke; at -15 deg: "
              f"alpha {math.degrees(report.final_alpha_rad):+.1f} deg at the end (targets -20 and +15)")
    last = sent.get("last")
    if last is not None:
        print(f"last command sent: {len(last.chunk)} remaining steps, status {last.status.value}")
    return 0 if report.stopped_cleanly and not report.errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
