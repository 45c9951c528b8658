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

Layout guard (--layout, guards.layout): every signature also gets a LayoutGuard on
the same canonical maps (and grip presses), and the sweep is scored by it and by
both guards together (a frame is applied only if neither refuses). The guard
needs the estimator's yaw; no network is trained here, so an own frame is checked
as estimated at its true yaw and at +-layout_yaw_error_deg from it (the guard
searching its own yaw window about each) and counts as refused if any of the
three is (the estimators' mean errors on these objects are 0.3-2.3 deg,
docs/angle_tables.md), and another object's frame, whose yaw an estimator of
another object reads as anything, at every yaw on a grid of the guard's
yaw_step_deg and counts as refused only if it is refused at every one.

Unseen objects (--unseen): variants of every family that no signature, threshold
or floor was set on (unseen_objects(): a slimmer brush, other screws, a thinner
stem, a narrower straw and teacup handle, a smaller coin, a shorter key), swept
like the library's and scored by every library object's guards (refused %).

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


def unseen_objects() -> dict:
    """{name: ObjectSpec}: one variant per family, none of them in the library (sim.objects.OBJECTS)."""
    from equitac_sdk.sim.objects import BrushSpec, CoinSpec, KeySpec, ScrewSpec, StemSpec, StrawSpec, TeacupHandleSpec

    return {
        "brush_slim": BrushSpec(handle_diameter_mm=3.6, ferrule_diameter_mm=4.0, ferrule_width_mm=2.4, length_mm=11.0),
        "screw_m3x0.6": ScrewSpec(pitch_mm=0.6),
        "screw_m3.5x0.6": ScrewSpec(major_diameter_mm=3.5, pitch_mm=0.6, head_diameter_mm=3.8),
        "stem_thin": StemSpec(stem_diameter_mm=3.0, node_x_mm=-1.8, node_diameter_mm=3.6, thorn_x_mm=2.4,
                              thorn_y_mm=-0.5),
        "straw_narrow": StrawSpec(diameter_mm=4.2, texture_pitch_mm=0.8),
        "teacup_narrow": TeacupHandleSpec(width_mm=3.6, half_length_mm=4.5),
        "coin_small": CoinSpec(diameter_mm=10.0, relief_height_mm=0.12),
        "key_short": KeySpec(blade_width_mm=2.2, bow_diameter_mm=4.4),
    }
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
    p.add_argument("--layout", action="store_true",
                   help="also score the sweep with the layout guard (guards.layout) and with both guards together "
                        "(needs --depths)")
    p.add_argument("--layout-yaw-error-deg", type=float, default=3.0, metavar="DEG",
                   help="own frames are scored at their true yaw and this far either side of it (default 3)")
    p.add_argument("--layout-yaw-step-deg", type=float, default=None, metavar="DEG",
                   help="other objects' frames are scored at every yaw on a grid this fine (default: the guard's "
                        "yaw_step_deg, 3)")
    p.add_argument("--min-similarity", type=float, default=None,
                   help="layout guard threshold (default: the guard's, LayoutGuardConfig.min_similarity 0.75)")
    p.add_argument("--unseen", action="store_true",
                   help="also sweep objects outside the library (unseen_objects(): a variant of every family) and "
                        "score them with every library object's guards (needs --depths)")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def sim_maps(name, n_canonical, n_test, reconstructor):
    from equitac_sdk.sim.dataset import canonical_set, random_yaw_set

    can = canonical_set(name, n_frames=n_canonical, seed=0)
    test = random_yaw_set(name, n=n_test, seed=1)
    return ([reconstructor.reconstruct(f) for f in can.frames], [reconstructor.reconstruct(f) for f in test.frames],
            test.yaws_rad)


def sweep_sets(name, depths, offsets_mm, n_yaws, reconstructor) -> dict:
    """{depth: ([NormalMap], (n,) in-hand yaws rad)}: the object re-rendered at each press depth, n_yaws random
    yaws per offset, with the yaw each frame was rendered at.

    name: a library name or an ObjectSpec (its seed from its JSON then). Depths the object cannot be pressed to
    (its floor would touch the gel) are left out.
    """
    from equitac_sdk.errors import InputError
    from equitac_sdk.sim.dataset import render_object_set

    rng = np.random.default_rng(sum(map(ord, name if isinstance(name, str) else name.model_dump_json())))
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
        out[float(d)] = ([reconstructor.reconstruct(f) for f in frames], yaws)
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


def layout_refuses_own(guard, normal_map, yaw_rad: float, error_deg: float) -> bool:
    """The layout guard refuses an own frame estimated at its true yaw or at +-error_deg from it (module
    docstring); the guard searches its own yaw window about each."""
    from equitac_sdk.correction.protocols import YawEstimate
    from equitac_sdk.geometry.so2 import encode_double_angle, wrap_to_half_pi_float

    if not normal_map.contact_mask.any():
        return True
    for e in (0.0, -error_deg, error_deg):
        a = wrap_to_half_pi_float(-yaw_rad + math.radians(e))
        if guard.check_estimate(normal_map, YawEstimate(encode_double_angle(a), a, 1.0)) is not None:
            return True
    return False


def layout_refuses_other(guard, normal_map, step_deg: float) -> bool:
    """The layout guard refuses another object's frame at every yaw of a step_deg grid (module docstring): with
    step_deg the guard's yaw_step_deg, every estimate on that grid is refused (its window lies on the grid)."""
    if not normal_map.contact_mask.any():
        return True
    floor = guard.config.min_similarity
    for a in np.radians(np.arange(-90.0, 90.0, step_deg)):
        if guard.registration.similarity(normal_map, float(a), stop_at=floor) >= floor:
            return False
    return True


def guarded_rows(sigs, layouts, sweeps, error_deg: float, step_deg: float, unseen=None) -> dict:
    """Per signature: own false refusal (signature, layout, both; % of frames over every depth and offset) and
    other objects' sweep frames refused (the same three), and unseen objects' frames refused where given.

    sweeps / unseen: {object: {depth: ([NormalMap], yaws)}}.
    """
    def signature_refuses(a, m):
        return signature_score(sigs[a], m) > sigs[a].threshold

    def own(a):
        return [(signature_refuses(a, m), layout_refuses_own(layouts[a], m, float(y), error_deg))
                for maps, yaws in sweeps[a].values() for m, y in zip(maps, yaws)]

    def other(a, sets):  # {object b: [(signature refuses, layout refuses)] of b's frames}
        return {b: [(signature_refuses(a, m), layout_refuses_other(layouts[a], m, step_deg))
                    for maps, _ in by_depth.values() for m in maps] for b, by_depth in sets.items() if b != a}

    def rates(rows):
        r = np.array(rows, dtype=bool).reshape(-1, 2)
        return {"signature": float(r[:, 0].mean()), "layout": float(r[:, 1].mean()),
                "both": float((r[:, 0] | r[:, 1]).mean()), "frames": int(len(r))}

    out = {}
    for k, a in enumerate(sigs):
        print(f"[bench unknown-object] layout {k + 1}/{len(sigs)} {a}", file=sys.stderr, flush=True)
        others = other(a, sweeps)
        out[a] = {"own_false_refusal": rates(own(a)), "others_refused": rates([r for v in others.values() for r in v]),
                  "others_refused_by_object": {b: rates(v) for b, v in others.items()}}
        if unseen:
            seen_not = other(a, unseen)
            out[a]["unseen_refused"] = rates([r for v in seen_not.values() for r in v])
            out[a]["unseen_refused_by_object"] = {b: rates(v) for b, v in seen_not.items()}
    return out


def signature_score(signature, normal_map) -> float:
    """The signature's score of one map; inf for a map without contact (which the guard never passes)."""
    return signature.score(normal_map)[0] if normal_map.contact_mask.any() else float("inf")


def refusal_rate(signature, maps) -> tuple[float, list]:
    scores = [signature_score(signature, m) for m in maps]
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
    # the layout guard of the two frames on the held-out one, each turn estimated at its own yaw
    from equitac_sdk.correction.protocols import YawEstimate
    from equitac_sdk.geometry.so2 import encode_double_angle, wrap_to_half_pi_float
    from equitac_sdk.guards import LayoutGuard

    layout = LayoutGuard(np.stack([m.normals for m in maps[:2]]), maps[0].mm_per_px, trained_on="stick")
    alphas = [wrap_to_half_pi_float(-float(a)) for a in angles]
    layout_scores = [layout.similarity(nm, a) for nm, a in zip(held, alphas)]
    layout_refused = [layout.check_estimate(nm, YawEstimate(encode_double_angle(a), a, 1.0)) is not None
                      for nm, a in zip(held, alphas)]
    return {
        "layout_guard_on_held_out_turned_24x": {"false_refusal": float(np.mean(layout_refused)),
                                                "min_similarity": float(np.min(layout_scores)),
                                                "threshold": layout.config.min_similarity},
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
    from equitac_sdk.errors import ConfigError, EquitacError
    from equitac_sdk.guards import fit_signature
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, default_renderer
    from equitac_sdk.sim.objects import OBJECTS

    try:
        names = list(args.objects or OBJECTS)
        if (args.layout or args.unseen) and not args.depths:
            raise ConfigError("--layout and --unseen score the press-depth sweep; expected --depths too")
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
        other_note = (f"refusal of other objects: mean {100 * np.mean(others):.1f} %, min "
                      f"{100 * np.min(others):.1f} %; pairs refused >= 99 %: {sum(v >= 0.99 for v in others)}/"
                      f"{len(others)}" if others
                      else "no other object to refuse (one object)")
        print(f"\nfalse refusal on own frames: mean {100 * np.mean(own):.1f} %, max {100 * np.max(own):.1f} % "
              f"({names[int(np.argmax(own))]}); {other_note}")
        if args.depths:
            sets = {}
            for k, n in enumerate(names):
                print(f"[bench unknown-object] sweep {k + 1}/{len(names)} {n}: depths {args.depths} mm",
                      file=sys.stderr, flush=True)
                sets[n] = sweep_sets(n, args.depths, args.offsets_mm, args.sweep_yaws, rec)
            sweeps = {n: {d: maps for d, (maps, _) in by_depth.items()} for n, by_depth in sets.items()}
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
        if args.layout:
            layout = run_layout(args, names, data, grips, sigs, sets, rec)
            payload_layout = layout
        payload = {"protocol": {"objects": names, "test_frames": args.test_frames,
                                "canonical_frames": args.canonical_frames, "threshold": sigs[names[0]].threshold,
                                "grip_depths_mm": {n: grips[n][1] for n in names}},
                   "refusal_matrix": matrix}
        if args.layout:
            payload["layout"] = payload_layout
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
                 real["default_bundle_signature_on_stick"]["min_score"]],
                ["stick layout guard (2 frames) on held-out frame x24 turns: false refusal (min correlation)",
                 100 * real["layout_guard_on_held_out_turned_24x"]["false_refusal"],
                 real["layout_guard_on_held_out_turned_24x"]["min_similarity"]]])
            payload["real_gelsight_mini"] = real
        write_json(args.json, payload)
    except EquitacError as exc:
        print(f"equitac bench unknown-object: {exc}", file=sys.stderr)
        return 1
    return 0


def run_layout(args, names, data, grips, sigs, sweeps, rec) -> dict:
    """The --layout (and --unseen) part of run(): prints its tables, returns the JSON's "layout" entry.

    sweeps: {object: sweep_sets(...)}, the depth sweep's frames (scored again here, not rendered again)."""
    from equitac_sdk.bench.report import print_table
    from equitac_sdk.guards import LayoutGuard, LayoutGuardConfig

    cfg = LayoutGuardConfig() if args.min_similarity is None else LayoutGuardConfig(min_similarity=args.min_similarity)
    if args.layout_yaw_step_deg is None:
        args.layout_yaw_step_deg = cfg.yaw_step_deg
    layouts = {n: LayoutGuard(np.stack([m.normals for m in data[n][0]]), data[n][0][0].mm_per_px, cfg,
                              grip_presses=[m.normals for m in grips[n][0]] or None, trained_on=n) for n in names}
    unseen = {}
    if args.unseen:
        for k, (n, spec) in enumerate(unseen_objects().items()):
            print(f"[bench unknown-object] unseen {k + 1}/{len(unseen_objects())} {n}: depths {args.depths} mm",
                  file=sys.stderr, flush=True)
            unseen[n] = sweep_sets(spec, args.depths, args.offsets_mm, args.sweep_yaws, rec)
    rows = guarded_rows(sigs, layouts, sweeps, args.layout_yaw_error_deg, args.layout_yaw_step_deg, unseen or None)
    kinds = ("signature", "layout", "both")
    cols = ["signature"] + [f"own {k}" for k in kinds] + [f"others {k}" for k in kinds]
    cols += [f"unseen {k}" for k in kinds] if unseen else []
    table = [[a] + [100.0 * rows[a]["own_false_refusal"][k] for k in kinds]
             + [100.0 * rows[a]["others_refused"][k] for k in kinds]
             + ([100.0 * rows[a]["unseen_refused"][k] for k in kinds] if unseen else []) for a in names]
    grip_note = " with grip presses" if any(grips[n][0] for n in names) else ""
    print_table(f"layout guard (min_similarity {cfg.min_similarity:g}{grip_note}): own frames falsely refused % and "
                f"other objects' frames refused % over the sweep (depths {list(args.depths)} mm, offsets "
                f"{list(args.offsets_mm)} mm), by the signature, the layout guard and both; own at the true yaw "
                f"+-{args.layout_yaw_error_deg:g} deg, others at every {args.layout_yaw_step_deg:g} deg", cols, table)
    for key, what in (("others_refused_by_object", "library objects"), ("unseen_refused_by_object", "unseen objects")):
        if key not in rows[names[0]]:
            continue
        objs = list(rows[names[0]][key]) if len(names) == 1 else sorted({b for a in names for b in rows[a][key]})
        print_table(f"both guards: {what}' sweep frames refused % (rows: signature of, columns: frames of)",
                    ["signature"] + objs, [[a] + [100.0 * rows[a][key][b]["both"] if b in rows[a][key] else "-"
                                                 for b in objs] for a in names])
    def over_signatures(fn, key, kind):
        return float(fn([rows[a][key][kind] for a in names]))

    summary = {kind: {"own_false_refusal": over_signatures(np.mean, "own_false_refusal", kind),
                      "own_false_refusal_max": over_signatures(np.max, "own_false_refusal", kind),
                      "others_refused": over_signatures(np.mean, "others_refused", kind),
                      "others_refused_min": over_signatures(np.min, "others_refused", kind)} for kind in kinds}
    for kind in kinds:
        if unseen:
            summary[kind]["unseen_refused"] = over_signatures(np.mean, "unseen_refused", kind)
            summary[kind]["unseen_refused_min"] = over_signatures(np.min, "unseen_refused", kind)
        line = (f"{kind}: own false refusal mean {100 * summary[kind]['own_false_refusal']:.1f} %, max "
                f"{100 * summary[kind]['own_false_refusal_max']:.1f} %; others refused mean "
                f"{100 * summary[kind]['others_refused']:.1f} %, min "
                f"{100 * summary[kind]['others_refused_min']:.1f} %")
        if unseen:
            line += (f"; unseen objects refused mean {100 * summary[kind]['unseen_refused']:.1f} %, min "
                     f"{100 * summary[kind]['unseen_refused_min']:.1f} %")
        print(line)
    return {"min_similarity": cfg.min_similarity, "max_shift_mm": cfg.max_shift_mm,
            "yaw_error_deg": args.layout_yaw_error_deg, "yaw_step_deg": args.layout_yaw_step_deg,
            "unseen_objects": {n: s.model_dump(mode="json") | {"kind": s.kind} for n, s in unseen_objects().items()}
            if unseen else {}, "rows": rows, "summary": summary}
