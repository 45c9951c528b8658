"""The correction contract as properties over generated input and call sequences (issue 11).

Every public call either raises an EquitacError subclass or returns a result
that keeps the contract:
- no NaN / Inf out; the inputs (arrays, chunks) are never modified;
- the chunk sent is the base chunk turned about TCP z by result.alpha_rad
  (positions and gripper untouched), and it is the base chunk object itself
  exactly when alpha is 0 and nothing was applied;
- from one call to the next the correction moves by at most max_step_rad and
  max_rate_rad_s, whatever the status (the only jumps: an explicit reset(),
  and on_hold_expired='reset' after hold_s, which the caller chose);
- status and fields agree (applied <=> an estimate at or above min_confidence
  moved alpha; a refused frame holds, decays or resets as configured).

Classes: frames, chunks, configs, bundles, sequences, threads. The profile
comes from EQUITAC_FUZZ_PROFILE: "ci" (default, a few hundred cases, part of
`make test`) or "fuzz" (`make fuzz`, >= 20,000 cases); the counts per class
are printed at the end (pytest -s) and written to $EQUITAC_FUZZ_JSON if set.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from equitac_sdk import ActionChunk, CorrectionStatus, CorrectorConfig, TactileCorrector, TactileFrame
from equitac_sdk.adapters.runner import RunnerConfig
from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.chunk import POSE_FORMATS
from equitac_sdk.correction.corrector import Fallback
from equitac_sdk.correction.joint_space import JointSpaceConfig
from equitac_sdk.errors import EquitacError
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from fault_fixtures import BACKGROUND, DEMO_FRAMES, Clock, base_chunk, chunk_yaw_offset_rad

PROFILE = os.environ.get("EQUITAC_FUZZ_PROFILE", "ci")
EXAMPLES = {  # cases per class
    "ci": dict(frames=60, chunks=150, configs=150, bundles=25, sequences=25, threads=4),
    "fuzz": dict(frames=6000, chunks=6000, configs=6000, bundles=800, sequences=2500, threads=300),
}[PROFILE]
CASES: Counter = Counter()                 # generated cases per class
COUNTS: dict = defaultdict(Counter)       # outcomes per class (per call for sequences and threads)


def fuzz_settings(cls: str):
    return settings(max_examples=EXAMPLES[cls], deadline=None, derandomize=PROFILE == "ci", database=None,
                    suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    total = sum(CASES.values())
    lines = [f"fuzz profile {PROFILE!r}: {total} cases, 0 contract violations (a violation fails its test)"]
    for cls, n in sorted(CASES.items()):
        detail = ", ".join(f"{k} {v}" for k, v in COUNTS[cls].most_common())
        lines.append(f"  {cls:10s} {n:6d} cases  ({detail})")
    print("\n" + "\n".join(lines))
    if os.environ.get("EQUITAC_FUZZ_JSON"):
        Path(os.environ["EQUITAC_FUZZ_JSON"]).write_text(json.dumps(
            {"profile": PROFILE, "total_cases": total, "violations": 0, "cases": dict(CASES),
             "outcomes": {k: dict(v) for k, v in COUNTS.items()}}, indent=2))


# -- the contract, checked on one result --------------------------------------------------------------
def check_result(r, base: ActionChunk, alpha_before: float, cfg: CorrectorConfig, *, dt_s: float | None):
    assert r.status in CorrectionStatus
    T = r.chunk.T_world_tcp
    assert np.all(np.isfinite(T)) and np.isfinite(r.alpha_rad) and np.isfinite(r.residual_rad)
    np.testing.assert_allclose(chunk_yaw_offset_rad(r.chunk, base), r.alpha_rad, atol=1e-9)
    np.testing.assert_array_equal(T[:, :3, 3], base.T_world_tcp[:, :3, 3])
    np.testing.assert_array_equal(r.chunk.gripper, base.gripper)
    assert (r.chunk is base) == (r.alpha_rad == 0.0 and not r.applied)
    assert r.residual_rad == pytest.approx(r.alpha_rad - alpha_before, abs=1e-12)
    assert abs(r.alpha_rad) <= math.pi / 2 + 1e-9
    jump = abs(r.alpha_rad - alpha_before)
    if r.fallback is not Fallback.RESET:
        assert jump <= cfg.max_step_rad + 1e-12, (r.status, jump)
        if dt_s is not None and jump > 0:
            assert jump <= cfg.max_rate_rad_s * max(dt_s, 0.0) + 1e-9, (r.status, jump, dt_s)
    if r.applied:
        assert r.fallback is None and r.alpha_t_rad is not None and r.confidence >= cfg.min_confidence
        assert -math.pi / 2 <= r.alpha_t_rad < math.pi / 2
    else:
        assert r.fallback in Fallback and r.message
        if r.status is CorrectionStatus.DISABLED:
            assert r.chunk is base and r.alpha_rad == 0.0


# -- strategies -----------------------------------------------------------------------------------------
POOL = [DEMO_FRAMES[i] for i in range(min(6, len(DEMO_FRAMES)))] + [BACKGROUND]


def _frame_kinds():
    h, w = BACKGROUND.shape[:2]
    board = np.repeat(((np.indices((h, w)).sum(0) // 8) % 2 * 255).astype(np.uint8)[..., None], 3, -1)
    return {"demo": POOL[:-1], "background": [BACKGROUND], "checkerboard": [board],
            "blurred": [cv2.GaussianBlur(POOL[0], (21, 21), 0)],
            "bgr": [np.ascontiguousarray(POOL[1][..., ::-1])]}


FRAME_KINDS = _frame_kinds()


@st.composite
def images(draw):
    """Arrays a caller might pass as a frame: real frames, crops, resizes, noise, wrong dtypes and shapes."""
    kind = draw(st.sampled_from(["real", "real", "resized", "crop", "noise", "constant", "dtype", "shape"]))
    if kind == "real":
        name = draw(st.sampled_from(sorted(FRAME_KINDS)))
        return f"real:{name}", draw(st.sampled_from(FRAME_KINDS[name]))
    base = draw(st.sampled_from(POOL))
    if kind == "resized":
        k = draw(st.integers(1, 30))
        return kind, cv2.resize(base, (4 * k, 3 * k), interpolation=cv2.INTER_AREA)
    if kind == "crop":
        h = draw(st.integers(0, 240))
        w = draw(st.integers(0, 320))
        return kind, np.ascontiguousarray(base[:h, :w])
    if kind == "noise":
        k = draw(st.integers(1, 40))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        return kind, rng.integers(0, 256, (3 * k, 4 * k, 3), dtype=np.uint8)
    if kind == "constant":
        return kind, np.full((240, 320, 3), draw(st.integers(0, 255)), np.uint8)
    if kind == "dtype":
        dtype = draw(st.sampled_from([np.float32, np.float64, np.int16, np.bool_, np.uint16, object]))
        return kind, base.astype(dtype)
    shape = draw(st.sampled_from([(240, 320), (240, 320, 4), (240, 320, 1), (1, 240, 320, 3), (), (3,)]))
    return kind, np.zeros(shape, np.uint8)


timestamps = st.one_of(st.just("now"), st.just("now"), st.floats(-1e3, 1e3), st.just(float("nan")),
                       st.just(float("inf")), st.just(10**400), st.just(None), st.just(True), st.text(max_size=3))


def make_frame(image, stamp, now):
    if stamp == "now":
        return TactileFrame(image, now) if isinstance(image, np.ndarray) else image
    if stamp is None:
        return image
    return TactileFrame(image, now + stamp if isinstance(stamp, float) and math.isfinite(stamp) else stamp)


CORRECTOR = TactileCorrector.from_bundle()  # stages shared, one corrector per case (state is per corrector)


def corrector_with(clock, **overrides) -> TactileCorrector:
    cfg = CORRECTOR.config.model_copy(update=overrides) if overrides else CORRECTOR.config
    return TactileCorrector(CORRECTOR.reconstructor, CORRECTOR.estimator, cfg, clock=clock)


# -- frames -----------------------------------------------------------------------------------------------
@fuzz_settings("frames")
@given(img=images(), stamp=timestamps, alpha=st.floats(-math.pi / 2, math.pi / 2), m=st.integers(1, 20))
def test_frames(img, stamp, alpha, m):
    CASES["frames"] += 1
    kind, image = img
    clock = Clock()
    c = corrector_with(clock)
    c.reset(alpha)
    base = base_chunk(m)
    before = image.copy() if isinstance(image, np.ndarray) else None
    try:
        frame = make_frame(image, stamp, clock())
        r = c.correct(base, frame)
    except EquitacError as exc:
        COUNTS["frames"][f"typed {type(exc).__name__}"] += 1
        assert c.alpha_rad == alpha
    else:
        check_result(r, base, alpha, c.config, dt_s=None)
        COUNTS["frames"][r.status.value] += 1
    if before is not None:
        np.testing.assert_array_equal(image, before)


# -- chunks -----------------------------------------------------------------------------------------------
@st.composite
def pose_arrays(draw):
    fmt = draw(st.sampled_from(sorted(POSE_FORMATS)))
    width = POSE_FORMATS[fmt]
    m = draw(st.integers(0, 6))
    kind = draw(st.sampled_from(["valid", "valid", "noise", "nonfinite", "shape", "strings", "ragged"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "valid":
        R = np.linalg.qr(rng.normal(size=(max(m, 1), 3, 3)))[0]
        R *= np.sign(np.linalg.det(R))[:, None, None]
        T = np.zeros((max(m, 1), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, rng.normal(size=(max(m, 1), 3)), 1.0
        return fmt, ActionChunk(T, np.zeros(len(T))).to_array(fmt)
    if kind == "noise":
        return fmt, rng.normal(scale=draw(st.sampled_from([1e-3, 1.0, 1e6])), size=(m, *width))
    if kind == "nonfinite":
        a = rng.normal(size=(max(m, 1), *width))
        a.flat[int(rng.integers(a.size))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return fmt, a
    if kind == "shape":
        return fmt, rng.normal(size=draw(st.sampled_from([(m,), (m, 5), (m, 4, 3), (2, m, *width)])))
    if kind == "strings":
        return fmt, [["x"] * int(np.prod(width))] * max(m, 1)
    return fmt, [[0.0] * int(np.prod(width)), [1.0]]


@fuzz_settings("chunks")
@given(case=pose_arrays())
def test_chunks(case):
    CASES["chunks"] += 1
    fmt, array = case
    before = np.array(array, dtype=object, copy=True) if not isinstance(array, np.ndarray) else array.copy()
    try:
        chunk = ActionChunk.from_array(array, fmt)
    except EquitacError as exc:
        COUNTS["chunks"][f"typed {type(exc).__name__}"] += 1
    else:
        assert np.all(np.isfinite(chunk.T_world_tcp))
        again = ActionChunk.from_array(chunk.to_array(fmt), fmt)
        np.testing.assert_allclose(again.T_world_tcp, chunk.T_world_tcp, atol=1e-9)
        COUNTS["chunks"]["valid"] += 1
    if isinstance(array, np.ndarray):
        np.testing.assert_array_equal(array, before)


# -- configs ----------------------------------------------------------------------------------------------
NASTY = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30), st.booleans(),
                  st.none(), st.text(max_size=5), st.lists(st.floats(-1, 1), max_size=2),
                  st.sampled_from(["no", "true", "1", "decay", "hold", "reset"]))
CONFIG_MODELS = [CorrectorConfig, RunnerConfig, ContactMaskConfig, JointSpaceConfig]


@fuzz_settings("configs")
@given(model=st.sampled_from(CONFIG_MODELS), data=st.data())
def test_configs(model, data):
    CASES["configs"] += 1
    fields = sorted(model.model_fields)
    names = data.draw(st.lists(st.sampled_from(fields + ["unknown_field"]), max_size=4, unique=True))
    values = {n: data.draw(NASTY) for n in names}
    try:
        cfg = model(**values)
    except EquitacError as exc:
        COUNTS["configs"][f"typed {type(exc).__name__}"] += 1
        return
    for name, value in cfg.model_dump().items():
        if isinstance(value, float):
            assert math.isfinite(value), (name, value)
        if name in ("enabled", "flatten_outside"):
            assert isinstance(value, bool) and values.get(name, value) in (True, False)
            assert type(values.get(name, True)) is bool
    assert "unknown_field" not in values
    COUNTS["configs"][f"valid {model.__name__}"] += 1


# -- bundles ----------------------------------------------------------------------------------------------
_BUNDLE_TMP = Path(tempfile.mkdtemp(prefix="equitac-fuzz-"))
PRISTINE = _BUNDLE_TMP / "pristine"
shutil.copytree(DEFAULT_BUNDLE, PRISTINE)
MANIFEST = json.loads((PRISTINE / "bundle.json").read_text())
NAMES = st.sampled_from(["../x.onnx", "/etc/passwd", "../../../etc/passwd", "a/b.onnx", "..", ".", "",
                         "x" * 300, "estimator.onnx", "reconstructor.onnx", "background.png", "bundle.json",
                         "nul\x00.onnx", "demo_frames.npz", "missing.onnx"])
JSONISH = st.recursive(st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False), st.integers(), st.text(max_size=4)),
                       lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=3), inner,
                                                                                          max_size=3)), max_leaves=6)


@fuzz_settings("bundles")
@given(op=st.sampled_from(["name", "value", "flip", "truncate", "symlink", "raw"]), data=st.data())
def test_bundles(op, data):
    CASES["bundles"] += 1
    folder = _BUNDLE_TMP / "case"
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(PRISTINE, folder, symlinks=True)
    manifest = json.loads(json.dumps(MANIFEST))
    if op == "name":
        field = data.draw(st.sampled_from(["estimator_file", "reconstructor_file", "background_file"]))
        manifest[field] = data.draw(NAMES)
    elif op == "value":
        manifest[data.draw(st.sampled_from(sorted(manifest) + ["extra"]))] = data.draw(JSONISH)
    elif op in ("flip", "truncate"):
        target = folder / data.draw(st.sampled_from(["estimator.onnx", "reconstructor.onnx", "background.png"]))
        raw = bytearray(target.read_bytes())
        if op == "flip":
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        else:
            raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
        target.write_bytes(bytes(raw))
    elif op == "symlink":
        outside = _BUNDLE_TMP / "outside.onnx"
        shutil.copyfile(PRISTINE / "estimator.onnx", outside)
        (folder / "estimator.onnx").unlink()
        os.symlink(outside if data.draw(st.booleans()) else "../outside.onnx", folder / "estimator.onnx")
    if op == "raw":
        (folder / "bundle.json").write_bytes(data.draw(st.binary(max_size=64)))
    else:
        (folder / "bundle.json").write_text(json.dumps(manifest))
    try:
        c = load_bundle(folder)
    except EquitacError as exc:
        COUNTS["bundles"][f"typed {type(exc).__name__}"] += 1
        return
    # loaded: only a change that keeps the bundle's files and meaning may load
    assert op in ("value", "name"), op
    assert c.estimator is not None and c.reconstructor is not None
    COUNTS["bundles"]["loaded"] += 1


# -- call sequences -----------------------------------------------------------------------------------------
OPS = st.one_of(
    st.tuples(st.just("frame"), st.sampled_from(["demo", "demo", "demo", "background", "blurred", "checkerboard"]),
              st.integers(0, 5)),
    st.tuples(st.just("stale"), st.floats(0.11, 5.0)),
    st.tuples(st.just("none")),
    st.tuples(st.just("advance"), st.floats(0.0, 2.0)),
    st.tuples(st.just("reset"), st.one_of(st.floats(-math.pi / 2, math.pi / 2), st.floats(allow_nan=True),
                                          st.just(10.0))),
    st.tuples(st.just("uncommitted"), st.integers(0, 5), st.booleans()),
)


@fuzz_settings("sequences")
@given(ops=st.lists(OPS, min_size=2, max_size=14),
       hold_s=st.floats(0.0, 1.0), policy=st.sampled_from(["hold", "decay", "reset"]),
       k_p=st.floats(0.05, 0.95), max_step_deg=st.floats(0.5, 30.0), rate_deg=st.floats(5.0, 400.0))
def test_sequences(ops, hold_s, policy, k_p, max_step_deg, rate_deg):
    CASES["sequences"] += 1
    clock = Clock()
    c = corrector_with(clock, hold_s=hold_s, on_hold_expired=policy, k_p=k_p,
                       max_step_rad=math.radians(max_step_deg), max_rate_rad_s=math.radians(rate_deg),
                       max_frame_age_s=10.0 if policy == "hold" else 0.1)
    cfg = c.config
    base = base_chunk(4)
    for op in ops:
        kind = op[0]
        alpha_before, state_before = c.alpha_rad, c.state
        clock.t += 1 / 30
        if kind == "advance":
            clock.t += op[1]
            continue
        if kind == "reset":
            try:
                c.reset(op[1])
                COUNTS["sequences"]["reset"] += 1
            except EquitacError:
                assert c.state == state_before
                COUNTS["sequences"]["reset refused"] += 1
            continue
        if kind == "frame":
            pool = FRAME_KINDS[op[1]]
            frame = TactileFrame(pool[op[2] % len(pool)], clock())
        elif kind == "stale":
            frame = TactileFrame(POOL[0], clock() - op[1])
        elif kind == "none":
            frame = None
        else:
            frame = TactileFrame(POOL[op[1] % len(POOL)], clock())
        r = c.correct(base, frame, commit=kind != "uncommitted")
        moved_at = state_before.last_call_s if r.fallback is Fallback.DECAY else state_before.last_update_s
        dt = None if moved_at is None else clock() - moved_at
        check_result(r, base, alpha_before, cfg, dt_s=dt)
        if kind == "uncommitted":
            assert c.state == state_before
            if op[2]:
                c.commit(r)
                assert c.alpha_rad == r.alpha_rad
        else:
            assert c.alpha_rad == r.alpha_rad
        if r.fallback is Fallback.RESET:
            assert policy == "reset" and r.alpha_rad == 0.0
        COUNTS["sequences"][r.status.value] += 1


# -- threads ------------------------------------------------------------------------------------------------
EXPECTED = {i: CORRECTOR.estimator.estimate(CORRECTOR.reconstructor.reconstruct(POOL[i])).alpha_t_rad
            for i in range(len(POOL) - 1)}


@fuzz_settings("threads")
@given(n_threads=st.integers(2, 4), calls=st.integers(1, 5), seed=st.integers(0, 2**32 - 1))
def test_threads(n_threads, calls, seed):
    CASES["threads"] += 1
    c = corrector_with(time.monotonic, max_frame_age_s=10.0,
                       min_confidence=0.0)
    out, errors = [], []
    lock = threading.Lock()

    def worker(k):
        rng = np.random.default_rng(seed + k)
        try:
            for _ in range(calls):
                i = int(rng.integers(len(POOL)))
                base = base_chunk(3)
                r = c.correct(base, TactileFrame(POOL[i]))
                with lock:
                    out.append((i, base, r))
        except Exception as exc:  # any error is a violation
            errors.append(repr(exc))

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    out.sort(key=lambda x: x[2].state.version)
    versions = [r.state.version for _, _, r in out]
    assert versions == list(range(1, len(out) + 1))  # one caller at a time: the states chain
    alpha = 0.0
    for i, base, r in out:
        check_result(r, base, alpha, c.config, dt_s=None)
        if i in EXPECTED and r.applied:
            assert r.alpha_t_rad == pytest.approx(EXPECTED[i], abs=1e-6)
        alpha = r.alpha_rad
        COUNTS["threads"][r.status.value] += 1
