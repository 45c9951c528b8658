"""`equitac bench unknown-object`: how often the unknown-object guard refuses, own object vs every other.

Protocol (simulation, every frame re-rendered by Taxim, never an image turn):
for each library object, its signature is fitted on the canonical frames a
bundle is trained on (canonical_set: 5 frames at yaw 0, seed 0), reconstructed
as `equitac make-bundle` does (shipped calibration, the simulated sensor's
background and contact threshold); then every object's random-yaw test set
(random_yaw_set: 100 yaws in [-90, 90) deg, seed 1) is scored. The diagonal is
the false-refusal rate (aim <= 1 %), the rest the refusal rate (aim >= 99 %).

Press-depth sweep (--depths, issue 21): every object's own frames re-rendered at
those press depths (mm), each at --sweep-yaws random yaws and at the contact
offsets --offsets-mm (mm, random directions), scored by its own signature
(false refusals per depth) and by every other object's (refusals). A real grasp's
force varies from grasp to grasp; the aim is <= 1 % false refusal over 0.5-1.2 mm
with >= 99 % refusal of other objects.

Grip presses (--grip-depths, opt-in): each signature is also fitted on the object
at yaw 0 pressed at those depths, lightest first (sim.dataset.grip_press_set;
depths the object cannot take are left out), as a user captures grip presses
for `equitac bundle --grip-presses`; run the sweep with and without to compare.

Real data: the GelSight Mini stick frames (tests/data/gelsight_mini) through
the imported gs_sdk calibration: a signature fitted on two of them scores the
third and all three turned by 24 angles (false refusals), and the default
bundle's signature (a simulated key) scores them all (refusals).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

REAL_DATA = Path(__file__).resolve().parents[3] / "tests" / "data" / "gelsight_mini"
REAL_FRAMES = ("000000.png", "000003.png", "000005.png")


def register(subparsers):
    p = subparsers.add_parser("unknown-object", help="unknown-object guard: false refusals vs refusals of other objects")
    p.add_argument("--objects", nargs="+", default=None, help="library objects (default: all)")
    p.add_argument("--test-frames", type=int, default=100, help="random-yaw frames per object")
    p.add_argument("--canonical-frames", type=int, default=5)
    p.add_argument("--threshold", type=float, default=None, help="signature threshold (default: the guard's)")
    p.add_argument("--real-data", default=str(REAL_DATA), help="folder of the real Mini frames ('' to skip)")
    p.add_argument("--depths", type=float, nargs="+", default=None, metavar="MM",
                   help="also sweep press depths (mm), e.g. 0.5 0.6 0.7 0.8 0.9 1.0 1.1 1.2 (default: no sweep)")
    p.add_argument("--offsets-mm", type=float, nargs="+", default=(0.0, 1.0), metavar="MM",
                   help="contact offsets of the sweep (mm, random directions; default 0 1)")
    p.add_argument("--sweep-yaws", type=int, default=4, help="random yaws per depth and offset (default 4)")
    p.add_argument("--grip-depths", type=float, nargs="+", default=None, metavar="MM",
                   help="also fit each signature on grip presses at these depths (mm, lightest first), e.g. "
                        "0.5 0.6 0.7 0.8 0.9 1.0 1.1 1.2 (default: none, the canonical press only)")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def sim_maps(name, n_canonical, n_test, reconstructor):
    from equitac_sdk.sim.dataset import canonical_set, random_yaw_set

    can = canonical_set(name, n_frames=n_canonical, seed=0)
    test = random_yaw_set(name, n=n_test, seed=1)
    return ([reconstructor.reconstruct(f) for f in can.frames], [reconstructor.reconstruct(f) for f in test.frames],
            test.yaws_rad)


def sweep_maps(name, depths, offsets_mm, n_yaws, reconstructor) -> dict:
    """{depth: [NormalMap]}: the object re-rendered at each press depth, n_yaws random yaws per offset.

    Depths the object cannot be pressed to (its floor would touch the gel) are left out.
    """
    from equitac_sdk.errors import InputError
    from equitac_sdk.sim.dataset import render_object_set

    rng = np.random.default_rng(sum(map(ord, name)))
    out = {}
    for d in depths:
        yaws = rng.uniform(-np.pi, np.pi, n_yaws * len(offsets_mm))
        angle = rng.uniform(0.0, 2 * np.pi, yaws.size)
        radius = np.repeat(np.asarray(offsets_mm, dtype=np.float64), n_yaws)
        offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], -1)
        try:
            frames = render_object_set(name, yaws, offsets, press_depth_mm=float(d), seed=7, progress=False).frames
        except InputError:
            continue
        out[float(d)] = [reconstructor.reconstruct(f) for f in frames]
    return out


def grip_maps(name, depths, reconstructor) -> tuple[list, list[float]]:
    """([NormalMap], depths kept): the object at yaw 0 at each grip depth it can be pressed to, lightest first."""
    from equitac_sdk.errors import InputError
    from equitac_sdk.sim.dataset import grip_press_set

    maps, kept = [], []
    for d in sorted(float(v) for v in depths):
        try:
            frames = grip_press_set(name, [d], progress=False).frames
        except InputError:
            continue
        maps.append(reconstructor.reconstruct(frames[0]))
        kept.append(d)
    return maps, kept


def sweep_rows(sigs, sweeps) -> dict:
    """Own false refusal per object and depth, and refusal of every other object's sweep frames."""
    own = {a: {d: refusal_rate(sigs[a], maps)[0] for d, maps in sweeps[a].items()} for a in sigs}
    others = {a: float(np.mean([refusal_rate(sigs[a], maps)[0] for b in sigs if b != a
                                for maps in sweeps[b].values()])) for a in sigs if len(sigs) > 1}
    return {"own_false_refusal": own, "others_refused": others}


def refusal_rate(signature, maps) -> tuple[float, list]:
    scores = [signature.score(m)[0] if m.contact_mask.any() else float("inf") for m in maps]
    return float(np.mean([s > signature.threshold for s in scores])), scores


def real_rows(folder, threshold, default_signature):
    import cv2

    from equitac_sdk.guards import fit_signature
    from equitac_sdk.guards.unknown_object import rotated_maps
    from equitac_sdk.reconstruction import OnnxNormalReconstructor
    from equitac_sdk.tactile import NormalMap

    folder = Path(folder)
    rec = OnnxNormalReconstructor(folder / "reconstructor_gelsight_mini.onnx")
    maps = [rec.reconstruct(np.ascontiguousarray(cv2.imread(str(folder / f))[..., ::-1])) for f in REAL_FRAMES]
    extra = {} if threshold is None else {"threshold": threshold}
    sig = fit_signature(maps[:2], trained_on="stick", **extra)
    angles = np.radians(np.arange(0, 360, 15.0))
    turned = [NormalMap(n, m, nm.mm_per_px) for nm in maps for n, m in rotated_maps(nm.normals, nm.contact_mask,
                                                                                      angles)]
    held = [NormalMap(n, m, maps[2].mm_per_px) for n, m in rotated_maps(maps[2].normals, maps[2].contact_mask,
                                                                        angles)]
    own_all, s_all = refusal_rate(sig, turned)
    own_held, s_held = refusal_rate(sig, held)
    key_all, s_key = refusal_rate(default_signature, turned)
    return {
        "stick_signature_from": list(REAL_FRAMES[:2]),
        "held_out_frame_turned_24x": {"false_refusal": own_held, "max_score": float(np.max(s_held))},
        "all_three_turned_24x": {"false_refusal": own_all, "max_score": float(np.max(s_all))},
        "default_bundle_signature_on_stick": {"refusal": key_all, "min_score": float(np.min(s_key)),
                                              "trained_on": default_signature.trained_on},
        "threshold": sig.threshold,
    }


def run(args) -> int:
    from equitac_sdk.bench.report import print_table, write_json
    from equitac_sdk.bundle import read_manifest
    from equitac_sdk.errors import EquitacError
    from equitac_sdk.guards import fit_signature
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, default_renderer
    from equitac_sdk.sim.objects import OBJECTS

    try:
        names = list(args.objects or OBJECTS)
        path = default_reconstructor_path()
        contact = OnnxNormalReconstructor(path).contact_config.model_copy(
            update={"threshold_rgb_levels": SIM_CONTACT_THRESHOLD_RGB_LEVELS})
        rec = OnnxNormalReconstructor(path, background=default_renderer().background(), contact_config=contact)
        data = {}
        for k, n in enumerate(names):
            print(f"[bench unknown-object] {k + 1}/{len(names)} {n}: rendering / reconstructing", file=sys.stderr,
                  flush=True)
            data[n] = sim_maps(n, args.canonical_frames, args.test_frames, rec)
        extra = {} if args.threshold is None else {"threshold": args.threshold}
        grips = {n: grip_maps(n, args.grip_depths, rec) if args.grip_depths else ([], []) for n in names}
        sigs = {n: fit_signature(data[n][0], trained_on=n, grip_maps=grips[n][0], **extra) for n in names}
        if args.grip_depths:
            print(f"signatures with grip presses at {sorted(args.grip_depths)} mm (those each object can take)")
        matrix = {a: {b: refusal_rate(sigs[a], data[b][1])[0] for b in names} for a in names}
        rows = [[a] + [100.0 * matrix[a][b] for b in names] for a in names]
        print_table(f"refused % (rows: signature of, columns: frames of; {args.test_frames} random yaws each; "
                    f"threshold {sigs[names[0]].threshold})", ["signature"] + names, rows)
        own = [matrix[a][a] for a in names]
        others = [matrix[a][b] for a in names for b in names if a != b]
        print(f"\nfalse refusal on own frames: mean {100 * np.mean(own):.1f} %, max {100 * np.max(own):.1f} % "
              f"({names[int(np.argmax(own))]}); refusal of other objects: mean {100 * np.mean(others):.1f} %, "
              f"min {100 * np.min(others):.1f} %; pairs refused >= 99 %: {sum(v >= 0.99 for v in others)}/"
              f"{len(others)}")
        if args.depths:
            sweeps = {}
            for k, n in enumerate(names):
                print(f"[bench unknown-object] sweep {k + 1}/{len(names)} {n}: depths {args.depths} mm",
                      file=sys.stderr, flush=True)
                sweeps[n] = sweep_maps(n, args.depths, args.offsets_mm, args.sweep_yaws, rec)
            sweep = sweep_rows(sigs, sweeps)
            depths = sorted({d for s_ in sweeps.values() for d in s_})
            own_rows = [[a] + [("-" if d not in sweep["own_false_refusal"][a]
                                else 100.0 * sweep["own_false_refusal"][a][d]) for d in depths]
                        + [100.0 * sweep["others_refused"].get(a, float("nan"))] for a in names]
            print_table(f"press-depth sweep: own frames falsely refused % per depth (mm; {args.sweep_yaws} yaws x "
                        f"offsets {list(args.offsets_mm)} mm each), and other objects' sweep frames refused %",
                        ["signature"] + [f"{d:g}" for d in depths] + ["others refused"], own_rows)
            all_own = [v for a in names for v in sweep["own_false_refusal"][a].values()]
            print(f"\npress-depth sweep: own false refusal mean {100 * np.mean(all_own):.1f} %, max "
                  f"{100 * np.max(all_own):.1f} %; other objects refused mean "
                  f"{100 * np.mean(list(sweep['others_refused'].values()) or [float('nan')]):.1f} %")
        payload = {"protocol": {"objects": names, "test_frames": args.test_frames,
                                "canonical_frames": args.canonical_frames, "threshold": sigs[names[0]].threshold,
                                "grip_depths_mm": {n: grips[n][1] for n in names}},
                   "refusal_matrix": matrix}
        if args.depths:
            payload["depth_sweep"] = {"depths_mm": list(args.depths), "offsets_mm": list(args.offsets_mm),
                                      "yaws_per_offset": args.sweep_yaws,
                                      "own_false_refusal": {a: {f"{d:g}": v for d, v in r.items()}
                                                            for a, r in sweep["own_false_refusal"].items()},
                                      "others_refused": sweep["others_refused"]}
        if args.real_data:
            from equitac_sdk.bundle import DEFAULT_BUNDLE

            _, manifest = read_manifest(DEFAULT_BUNDLE)
            default_sig = manifest.object_signature
            if default_sig is None:
                print("the default bundle has no object signature; real-data rows use the key's signature from "
                      "this run", file=sys.stderr)
                default_sig = sigs.get("key") or fit_signature(sim_maps("key", args.canonical_frames, 1, rec)[0],
                                                               trained_on="key")
            real = real_rows(args.real_data, args.threshold, default_sig)
            print_table("real GelSight Mini stick (imported gs_sdk calibration)", ["case", "rate %", "score"], [
                ["stick signature (2 frames) on held-out frame x24 turns: false refusal",
                 100 * real["held_out_frame_turned_24x"]["false_refusal"], real["held_out_frame_turned_24x"]["max_score"]],
                ["stick signature on all 3 frames x24 turns: false refusal",
                 100 * real["all_three_turned_24x"]["false_refusal"], real["all_three_turned_24x"]["max_score"]],
                [f"default bundle ({default_sig.trained_on}) signature on the stick x72: refusal",
                 100 * real["default_bundle_signature_on_stick"]["refusal"],
                 real["default_bundle_signature_on_stick"]["min_score"]]])
            payload["real_gelsight_mini"] = real
        write_json(args.json, payload)
    except EquitacError as exc:
        print(f"equitac bench unknown-object: {exc}", file=sys.stderr)
        return 1
    return 0
