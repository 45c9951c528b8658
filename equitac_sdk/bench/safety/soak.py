"""`equitac bench soak`: a long run of correct() with faults in it; memory, latency drift, the lock's cost.

What a robot sees over a shift, compressed: N calls (default 20,000) at a
simulated 60 Hz on the bundle's real demo frames, mixed with lost contact
(the bundle's no-contact background), stale frames, missing frames and
frames of new sizes (each a new cache entry for the reconstructor). Printed
and saved (--json):
- RSS (resident memory, MiB) at the start, after warm-up and at the end, and
  its growth after warm-up: a leak or an unbounded cache shows here;
- correct() latency p50 / p99 in the first and the last tenth of the run
  (drift), per status;
- the lock's cost: correct() p50 with the lock (the public call) and
  without it (the same work through the unlocked internal call),
  interleaved on the same frames, plus an uncontended acquire/release;
- the contract over the whole run: the largest change of the correction
  between calls, against max_step_rad;
- with --size-sweep-passes K: K passes over 120 frame sizes of the bundle's
  aspect (each a new entry of the reconstructor's size-bounded cache), RSS
  and cache bytes after each pass: a plateau, not a climb.
"""
from __future__ import annotations

import math
import resource
import time
from collections import Counter
from typing import Any, cast

import numpy as np

from equitac_sdk.bench.report import latency_stats_ms, print_table, write_json


def register(subparsers):
    p = subparsers.add_parser("soak", help="20,000 correct() calls with faults: RSS growth, latency drift, lock cost")
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--calls", type=int, default=20_000)
    p.add_argument("--lock-repeats", type=int, default=500, help="calls per arm of the lock-cost comparison")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size-sweep-passes", type=int, default=0,
                   help="passes over 120 frame sizes after the soak (RSS per pass); 0 = none")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def rss_mib() -> float:
    """Current resident set size (MiB) from /proc, else the peak from getrusage."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:  # not Linux
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class SimClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def _scenario(rng, frames, background, k):
    """(kind, image or None, age s) for call k: mostly contact, with the faults of a real run."""
    u = rng.random()
    if u < 0.70:
        return "contact", frames[(k // 200) % len(frames)], 0.0
    if u < 0.85:
        return "no_contact", background, 0.0
    if u < 0.92:
        return "stale", frames[0], 0.5
    if u < 0.97:
        return "no_frame", None, 0.0
    return "new_size", None, 0.0


def _size_sweep(corrector, base, frame, passes: int, clock) -> list:
    """RSS after each pass over 120 sizes (24x32 ... 381x508 px for a 3:4 frame)."""
    import cv2

    from equitac_sdk import TactileFrame

    h, w = frame.shape[:2]
    out = [{"pass": 0, "rss_mib": rss_mib(), "cache_mib": corrector.reconstructor.cache_nbytes / 2**20}]
    for p in range(1, passes + 1):
        for k in range(8, 128):
            hw = (h * k // 80, w * k // 80)
            img = cv2.resize(frame, (hw[1], hw[0]), interpolation=cv2.INTER_AREA if hw[0] < h else cv2.INTER_LINEAR)
            clock.t += 1 / 60
            corrector.correct(base, TactileFrame(img, clock()))
        out.append({"pass": p, "rss_mib": rss_mib(), "cache_mib": corrector.reconstructor.cache_nbytes / 2**20})
        print(f"[soak] size sweep pass {p}/{passes}: RSS {out[-1]['rss_mib']:.1f} MiB", flush=True)
    return out


def run(args) -> int:
    import cv2

    from equitac_sdk import TactileCorrector, TactileFrame
    from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.geometry.se3 import homogeneous, rot_z

    if args.calls < 100 or args.lock_repeats < 10:
        from equitac_sdk.errors import ConfigError

        raise ConfigError(f"--calls {args.calls} / --lock-repeats {args.lock_repeats}; expected >= 100 and >= 10")
    cv2.setNumThreads(1)
    folder = DEFAULT_BUNDLE if args.bundle is None else args.bundle
    _, manifest = read_manifest(folder)
    clock = SimClock()
    corrector = TactileCorrector.from_bundle(folder, clock=clock)
    demo = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]
    h, w = manifest.frame_hw_px
    frames = [cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) if f.shape[:2] != (h, w) else f for f in demo]
    background = cast(Any, corrector.reconstructor).background  # the ONNX reconstructor's no-contact frame
    background = cv2.resize(background, (w, h), interpolation=cv2.INTER_AREA)
    steps = 16
    base = ActionChunk(homogeneous(np.repeat(rot_z(0.3)[None], steps, 0),
                                   np.stack([np.linspace(0.4, 0.5, steps), np.zeros(steps), np.full(steps, 0.2)], -1)),
                       np.zeros(steps))
    rng = np.random.default_rng(args.seed)
    rss = {"start_mib": rss_mib()}
    lat: list[float] = []
    statuses: Counter[str] = Counter()
    lat_by_status: dict[str, list[float]] = {}
    max_jump, prev_alpha = 0.0, 0.0
    sizes = [(h * k // 8, w * k // 8) for k in range(2, 17)]  # same aspect, new cache entries
    warmup = min(1000, args.calls // 10)
    t_run = time.perf_counter()
    for k in range(args.calls):
        clock.t += 1 / 60
        kind, image, age = _scenario(rng, frames, background, k)
        if kind == "new_size":
            hw = sizes[int(rng.integers(len(sizes)))]
            image = cv2.resize(frames[int(rng.integers(len(frames)))], (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
        frame = None if image is None else TactileFrame(image, clock() - age)
        t0 = time.perf_counter()
        r = corrector.correct(base, frame)
        dt = time.perf_counter() - t0
        lat.append(dt)
        statuses[r.status.value] += 1
        lat_by_status.setdefault(r.status.value, []).append(dt)
        max_jump = max(max_jump, abs(r.alpha_rad - prev_alpha))
        prev_alpha = r.alpha_rad
        if k + 1 == warmup:
            rss["after_warmup_mib"] = rss_mib()
        if (k + 1) % max(args.calls // 10, 1) == 0:
            print(f"[soak] {k + 1}/{args.calls} calls, RSS {rss_mib():.1f} MiB, "
                  f"last p50 {np.percentile(np.array(lat[-1000:]) * 1e3, 50):.2f} ms", flush=True)
    rss["end_mib"] = rss_mib()
    rss["growth_after_warmup_mib"] = rss["end_mib"] - rss.get("after_warmup_mib", rss["start_mib"])
    wall = time.perf_counter() - t_run
    tenth = max(len(lat) // 10, 1)
    first, last = latency_stats_ms(lat[:tenth]), latency_stats_ms(lat[-tenth:])

    # the lock's cost, interleaved on the same contact frames (state reset between arms)
    locked: list[float] = []
    unlocked: list[float] = []
    for i in range(args.lock_repeats):
        img = frames[i % len(frames)]
        for arm in ((locked, corrector.correct), (unlocked, None)) if i % 2 == 0 else \
                ((unlocked, None), (locked, corrector.correct)):
            samples, call = arm
            clock.t += 1 / 60
            frame = TactileFrame(img, clock())
            t0 = time.perf_counter()
            if call is None:
                corrector._correct(base, frame, True)  # the same work without taking the lock
            else:
                call(base, frame)
            samples.append(time.perf_counter() - t0)
    n_acq = 100_000
    t0 = time.perf_counter()
    for _ in range(n_acq):
        with corrector.lock:
            pass
    acquire_us = (time.perf_counter() - t0) / n_acq * 1e6
    lock: dict[str, Any] = {"with_lock": latency_stats_ms(locked), "without_lock": latency_stats_ms(unlocked),
            "acquire_release_us": acquire_us}

    print_table(f"soak: {args.calls} correct() calls in {wall:.1f} s (simulated 60 Hz, 1 thread)",
                ["", "value"],
                [["RSS start (MiB)", rss["start_mib"]], ["RSS after warm-up (MiB)", rss.get("after_warmup_mib", 0.0)],
                 ["RSS end (MiB)", rss["end_mib"]], ["RSS growth after warm-up (MiB)", rss["growth_after_warmup_mib"]],
                 ["p50 first 10 % (ms)", first["p50_ms"]], ["p50 last 10 % (ms)", last["p50_ms"]],
                 ["p99 first 10 % (ms)", first["p99_ms"]], ["p99 last 10 % (ms)", last["p99_ms"]],
                 ["largest change of alpha between calls (deg)", math.degrees(max_jump)],
                 ["max_step_rad (deg)", math.degrees(corrector.config.max_step_rad)]])
    print_table("statuses", ["status", "calls", "p50 ms", "p99 ms"],
                [[s, n, latency_stats_ms(lat_by_status[s])["p50_ms"], latency_stats_ms(lat_by_status[s])["p99_ms"]]
                 for s, n in statuses.most_common()])
    print_table(f"the lock's cost ({args.lock_repeats} calls per arm, interleaved)", ["", "p50 ms", "p99 ms"],
                [["correct() (with the lock)", lock["with_lock"]["p50_ms"], lock["with_lock"]["p99_ms"]],
                 ["same work without the lock", lock["without_lock"]["p50_ms"], lock["without_lock"]["p99_ms"]]])
    print(f"  uncontended acquire + release: {acquire_us:.3f} us")
    sweep = _size_sweep(corrector, base, frames[0], args.size_sweep_passes, clock) if args.size_sweep_passes else []
    if sweep:
        print_table("size sweep: 120 frame sizes per pass", ["after pass", "RSS MiB", "cache MiB"],
                    [[p["pass"], p["rss_mib"], p["cache_mib"]] for p in sweep])
    write_json(args.json, {"bench": "soak", "calls": args.calls, "wall_s": wall, "rss": rss, "size_sweep": sweep,
                           "latency_first_tenth": first, "latency_last_tenth": last,
                           "statuses": dict(statuses), "max_alpha_change_rad": max_jump,
                           "max_step_rad": corrector.config.max_step_rad, "lock": lock})
    return 0
