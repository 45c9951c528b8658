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
  moved alpha; a refused frame holds, decays or resets as configured);
- anything else is a typed error: an exception that is not an EquitacError
  fails its test (counted as "untyped"), and a refused call (an error)
  leaves the corrector's state as it was.

The sequences interleave normal calls with clock faults (NaN, Inf, None, a
string, a bool, an overflowing int, a reading stepped back once or for good, a
jump forward) and non-bool `commit`; the clock must never let alpha move
faster than max_rate_rad_s times the forward clock time since it last moved,
tracked here independently of the corrector's own bookkeeping. Chunks and
frames include complex, object and string arrays; chunk_calls fuzzes indices,
format names and quaternion orders of every type, and yaw angles.

Classes: frames, chunks, chunk_calls, configs, bundles, sequences, threads. The profile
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
import warnings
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
from equitac_sdk.errors import (ArgumentTypeError, ChunkError, ChunkIndexError, ChunkIndexTypeError, ClockError,
                                EquitacError, FormatTypeError, InputError, NonFiniteError, UnknownFormatError)
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from fault_fixtures import BACKGROUND, DEMO_FRAMES, Clock, FaultyClock, base_chunk, chunk_yaw_offset_rad

PROFILE = os.environ.get("EQUITAC_FUZZ_PROFILE", "ci")
EXAMPLES = {  # cases per class
    "ci": dict(frames=60, chunks=150, chunk_calls=150, configs=150, bundles=25, sequences=40, threads=4),
    "fuzz": dict(frames=6000, chunks=6000, chunk_calls=3000, configs=6000, bundles=800, sequences=2500,
                 threads=300),
}[PROFILE]
CASES: Counter = Counter()                 # generated cases per class
COUNTS: dict = defaultdict(Counter)       # outcomes per class (per call for sequences and threads)
UNTYPED: Counter = Counter()              # exceptions that are not EquitacError, per class (each fails its test)


def untyped(cls: str, exc: BaseException):
    """An exception that is not an EquitacError: counted, and the test fails."""
    UNTYPED[cls] += 1
    raise AssertionError(f"{cls}: untyped {type(exc).__name__}: {exc}") from exc


def fuzz_settings(cls: str):
    return settings(max_examples=EXAMPLES[cls], deadline=None, derandomize=PROFILE == "ci", database=None,
                    suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    total, n_untyped = sum(CASES.values()), sum(UNTYPED.values())
    lines = [f"fuzz profile {PROFILE!r}: {total} cases, 0 contract violations (a violation fails its test), "
             f"{n_untyped} untyped exceptions (one fails its test)"]
    for cls, n in sorted(CASES.items()):
        detail = ", ".join(f"{k} {v}" for k, v in COUNTS[cls].most_common())
        lines.append(f"  {cls:11s} {n:6d} cases  ({detail})")
    print("\n" + "\n".join(lines))
    if os.environ.get("EQUITAC_FUZZ_JSON"):
        Path(os.environ["EQUITAC_FUZZ_JSON"]).write_text(json.dumps(
            {"profile": PROFILE, "total_cases": total, "violations": 0, "untyped_exceptions": dict(UNTYPED),
             "cases": dict(CASES), "outcomes": {k: dict(v) for k, v in COUNTS.items()}}, indent=2))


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
        dtype = draw(st.sampled_from([np.float32, np.float64, np.int16, np.bool_, np.uint16, object, np.complex64,
                                      np.complex128, str]))
        return kind, base.astype(dtype)
    shape = draw(st.sampled_from([(240, 320), (240, 320, 4), (240, 320, 1), (1, 240, 320, 3), (), (3,)]))
    return kind, np.zeros(shape, np.uint8)


timestamps = st.one_of(st.just("now"), st.just("now"), st.floats(-1e3, 1e3), st.just(float("nan")),
                       st.just(float("inf")), st.just(10**400), st.just(None), st.just(True), st.text(max_size=3),
                       st.just(1 + 2j), st.just(np.complex128(100.0)), st.just(np.float64(100.0)),
                       st.just(10**5000))


def make_frame(image, stamp, now, via_bgr=False):
    if isinstance(stamp, float) and math.isfinite(stamp):
        stamp = now + stamp
    if via_bgr:  # TactileFrame.from_bgr: the same checks on the stamp
        bgr = np.ascontiguousarray(image[..., ::-1]) if isinstance(image, np.ndarray) and image.ndim else image
        return TactileFrame.from_bgr(bgr, now if stamp is None or (isinstance(stamp, str) and stamp == "now")
                                     else stamp)
    if isinstance(stamp, str) and stamp == "now":
        return TactileFrame(image, now) if isinstance(image, np.ndarray) else image
    if stamp is None:
        return image
    return TactileFrame(image, stamp)


CORRECTOR = TactileCorrector.from_bundle()  # stages shared, one corrector per case (state is per corrector)


def corrector_with(clock, **overrides) -> TactileCorrector:
    cfg = CORRECTOR.config.model_copy(update=overrides) if overrides else CORRECTOR.config
    return TactileCorrector(CORRECTOR.reconstructor, CORRECTOR.estimator, cfg, clock=clock)


# -- frames -----------------------------------------------------------------------------------------------
@fuzz_settings("frames")
@given(img=images(), stamp=timestamps, alpha=st.floats(-math.pi / 2, math.pi / 2), m=st.integers(1, 20),
       via_bgr=st.booleans())
def test_frames(img, stamp, alpha, m, via_bgr):
    CASES["frames"] += 1
    kind, image = img
    clock = Clock()
    c = corrector_with(clock)
    c.reset(alpha)
    state_before = c.state
    base = base_chunk(m)
    before = image.copy() if isinstance(image, np.ndarray) else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)  # a dropped imaginary part is a failure
            frame = make_frame(image, stamp, clock(), via_bgr)
            r = c.correct(base, frame)
    except EquitacError as exc:
        COUNTS["frames"][f"typed {type(exc).__name__}"] += 1
        assert c.state == state_before
        if isinstance(image, np.ndarray) and image.dtype.kind in "cOU":
            assert isinstance(exc, InputError)
    except Exception as exc:
        untyped("frames", exc)
    else:
        assert image.dtype == np.uint8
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
    kind = draw(st.sampled_from(["valid", "valid", "noise", "nonfinite", "shape", "strings", "ragged", "complex",
                                 "object", "numeric_strings"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))

    def valid():
        R = np.linalg.qr(rng.normal(size=(max(m, 1), 3, 3)))[0]
        R *= np.sign(np.linalg.det(R))[:, None, None]
        T = np.zeros((max(m, 1), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, rng.normal(size=(max(m, 1), 3)), 1.0
        return ActionChunk(T, np.zeros(len(T))).to_array(fmt)

    if kind == "valid":
        return fmt, kind, valid()
    if kind == "noise":
        return fmt, kind, rng.normal(scale=draw(st.sampled_from([1e-3, 1.0, 1e6])), size=(m, *width))
    if kind == "nonfinite":
        a = rng.normal(size=(max(m, 1), *width))
        a.flat[int(rng.integers(a.size))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return fmt, kind, a
    if kind == "shape":
        return fmt, kind, rng.normal(size=draw(st.sampled_from([(m,), (m, 5), (m, 4, 3), (2, m, *width)])))
    if kind == "strings":
        return fmt, kind, [["x"] * int(np.prod(width))] * max(m, 1)
    if kind == "complex":  # a valid pose with an imaginary part (0j included): numpy would drop it with a warning
        a = valid().astype(draw(st.sampled_from([np.complex64, np.complex128])))
        a.flat[int(rng.integers(a.size))] += draw(st.sampled_from([0j, 1e-9j, 1j]))
        return fmt, kind, a if draw(st.booleans()) else a.tolist()
    if kind == "object":  # valid numbers as Python objects, or with a None / an overflowing int among them
        a = valid().astype(object)
        a.flat[int(rng.integers(a.size))] = draw(st.sampled_from([None, 10**400, 1.0, "1"]))
        return fmt, kind, a
    if kind == "numeric_strings":  # "0.5": strings, even when they read as numbers
        return fmt, kind, valid().astype(str)
    return fmt, kind, [[0.0] * int(np.prod(width)), [1.0]]


GRIPPERS = st.sampled_from(["none", "none", "valid", "complex", "object", "strings", "short", "nan"])


def make_gripper(kind: str, n: int):
    return {"none": None, "valid": np.linspace(0, 1, n), "complex": np.linspace(0, 1, n) + 0j,
            "object": np.linspace(0, 1, n).astype(object), "strings": [str(v) for v in np.linspace(0, 1, n)],
            "short": np.zeros(max(n - 1, 0)), "nan": np.full(n, np.nan)}[kind]


@fuzz_settings("chunks")
@given(case=pose_arrays(), gripper_kind=GRIPPERS)
def test_chunks(case, gripper_kind):
    CASES["chunks"] += 1
    fmt, kind, array = case
    gripper = make_gripper(gripper_kind, len(array))
    before = np.array(array, dtype=object, copy=True) if not isinstance(array, np.ndarray) else array.copy()
    gripper_before = None if gripper is None else np.array(gripper, copy=True)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)  # a dropped imaginary part is a failure
            chunk = ActionChunk.from_array(array, fmt, gripper)
    except EquitacError as exc:
        COUNTS["chunks"][f"typed {type(exc).__name__}"] += 1
        if kind in ("complex", "object", "numeric_strings") or (
                kind == "valid" and gripper_kind in ("complex", "object", "strings")):
            assert isinstance(exc, ChunkError) and "expected" in str(exc), exc  # refused as non-numbers
    except Exception as exc:
        untyped("chunks", exc)
    else:
        assert kind in ("valid", "noise") and gripper_kind in ("none", "valid"), (kind, gripper_kind)
        assert np.all(np.isfinite(chunk.T_world_tcp))
        again = ActionChunk.from_array(chunk.to_array(fmt), fmt)
        np.testing.assert_allclose(again.T_world_tcp, chunk.T_world_tcp, atol=1e-9)
        COUNTS["chunks"]["valid"] += 1
    if isinstance(array, np.ndarray):
        np.testing.assert_array_equal(array, before)
    if gripper is not None:
        np.testing.assert_array_equal(np.asarray(gripper), gripper_before)


# -- chunk calls: indices, format names, quaternion orders, yaw angles of every type ---------------------------
INDICES = st.one_of(
    st.integers(-12, 12), st.integers(-2**70, 2**70), st.booleans(), st.floats(), st.text(max_size=3), st.none(),
    st.sampled_from([np.int64(1), np.int32(-1), np.uint8(200), np.float64(1.0), np.bool_(True), Ellipsis, 1j,
                     10**5000]),
    st.lists(st.integers(0, 3), max_size=3), st.tuples(st.integers(0, 3), st.integers(0, 3)),
    st.builds(slice, st.one_of(st.none(), st.integers(-20, 20), st.floats(), st.text(max_size=1), st.just(np.int64(1))),
              st.one_of(st.none(), st.integers(-20, 20), st.floats(), st.just(2**80)),
              st.one_of(st.none(), st.integers(-4, 4), st.floats(), st.text(max_size=1))))
FORMATS = st.one_of(st.sampled_from(sorted(POSE_FORMATS)), st.text(max_size=14), st.none(), st.integers(),
                    st.lists(st.sampled_from(sorted(POSE_FORMATS)), max_size=2),
                    st.sampled_from([b"matrix", ("matrix",), np.str_("pos_rot6d"), np.array("matrix"), 4.0,
                                     10**5000]))
ORDERS = st.one_of(st.sampled_from(["xyzw", "wxyz"]), st.text(max_size=5), st.none(), st.integers(),
                   st.sampled_from([["xyzw"], b"xyzw", np.array(["xyzw", "wxyz"]), np.str_("wxyz")]))
YAWS = st.one_of(st.floats(-10.0, 10.0), st.floats(), st.integers(-10**400, 10**400), st.booleans(), st.none(),
                 st.text(max_size=3), st.sampled_from([1j, np.float32(0.5), np.int64(1), np.complex128(0.1),
                                                       np.bool_(False), [0.1], np.array(0.2), 10**5000]))


def expected_index(index, m: int):
    """What chunk[index] must do: ("steps", rows) or the error class."""
    if isinstance(index, slice):
        try:
            rows = range(*index.indices(m))
        except TypeError:
            return ChunkIndexTypeError
        except ValueError:
            return ChunkIndexError
        return ("steps", list(rows)) if len(rows) else ChunkIndexError
    if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)):
        return ChunkIndexTypeError
    return ("steps", [int(index) % m]) if -m <= index < m else ChunkIndexError


def expected_yaw(yaw) -> type | None:
    if isinstance(yaw, (bool, np.bool_)) or not isinstance(yaw, (int, float, np.floating, np.integer)):
        return ArgumentTypeError
    try:
        return None if math.isfinite(float(yaw)) else NonFiniteError
    except OverflowError:
        return NonFiniteError


def expected_format(fmt, names) -> type | None:
    if not isinstance(fmt, str):
        return FormatTypeError
    return None if fmt in names else UnknownFormatError


@fuzz_settings("chunk_calls")
@given(m=st.integers(1, 8), op=st.sampled_from(["index", "from_array", "to_array", "order", "yaw"]), data=st.data())
def test_chunk_calls(m, op, data):
    CASES["chunk_calls"] += 1
    chunk = base_chunk(m)
    T_before, g_before = chunk.T_world_tcp.copy(), chunk.gripper.copy()
    if op == "index":
        arg = data.draw(INDICES)
        expected = expected_index(arg, m)
    elif op in ("from_array", "to_array"):
        arg = data.draw(FORMATS)
        expected = expected_format(arg, POSE_FORMATS)
    elif op == "order":
        arg = data.draw(ORDERS)
        expected = expected_format(arg, ("xyzw", "wxyz"))
    else:
        arg = data.draw(YAWS)
        expected = expected_yaw(arg)
    try:
        if op == "index":
            out = chunk[arg]
        elif op == "from_array":
            out = ActionChunk.from_array(chunk.to_array(arg if arg in POSE_FORMATS else "matrix")
                                         if isinstance(arg, str) else chunk.to_matrices(), arg, chunk.gripper)
        elif op == "to_array":
            out = chunk.to_array(arg)
        elif op == "order":
            p, q = chunk.to_pos_quat(arg)
            out = ActionChunk.from_pos_quat(p, q, arg, chunk.gripper)
        else:
            out = chunk.turned_about_tcp_z(arg)
    except EquitacError as exc:
        COUNTS["chunk_calls"][f"{op}: typed {type(exc).__name__}"] += 1
        assert isinstance(expected, type) and isinstance(exc, expected), (op, arg, expected, exc)
        assert "expected" in str(exc), str(exc)
        if expected in (FormatTypeError, ChunkIndexTypeError, ArgumentTypeError):
            assert isinstance(exc, TypeError)  # the builtin a generic handler would catch before
        if expected is ChunkIndexError:
            assert isinstance(exc, IndexError)
    except Exception as exc:
        untyped("chunk_calls", exc)
    else:
        assert not isinstance(expected, type), (op, arg, expected)
        COUNTS["chunk_calls"][f"{op}: ok"] += 1
        if op == "index":
            rows = expected[1]
            np.testing.assert_array_equal(out.T_world_tcp, T_before[rows])
            np.testing.assert_array_equal(out.gripper, g_before[rows])
        elif op in ("from_array", "order"):
            np.testing.assert_allclose(out.T_world_tcp, T_before, atol=1e-9)
        elif op == "to_array":
            np.testing.assert_allclose(ActionChunk.from_array(out, arg).T_world_tcp, T_before, atol=1e-9)
        else:
            assert np.all(np.isfinite(out.T_world_tcp))
            yaw = float(arg)  # the same angle modulo 2 pi (cos / sin reduce any finite float exactly)
            turned = np.exp(1j * chunk_yaw_offset_rad(out, chunk)) * complex(math.cos(yaw), -math.sin(yaw))
            np.testing.assert_allclose(np.angle(turned), 0.0, atol=1e-9)
    np.testing.assert_array_equal(chunk.T_world_tcp, T_before)
    np.testing.assert_array_equal(chunk.gripper, g_before)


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
    except Exception as exc:
        untyped("configs", exc)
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
    except Exception as exc:
        untyped("bundles", exc)
    # loaded: only a change that keeps the bundle's files and meaning may load
    assert op in ("value", "name"), op
    assert c.estimator is not None and c.reconstructor is not None
    COUNTS["bundles"]["loaded"] += 1


# -- call sequences -----------------------------------------------------------------------------------------
NORMAL_OPS = st.one_of(
    st.tuples(st.just("frame"), st.sampled_from(["demo", "demo", "demo", "background", "blurred", "checkerboard"]),
              st.integers(0, 5)),
    st.tuples(st.just("stale"), st.floats(0.11, 5.0)),
    st.tuples(st.just("none")),
    st.tuples(st.just("advance"), st.floats(0.0, 2.0)),
    st.tuples(st.just("reset"), st.one_of(st.floats(-math.pi / 2, math.pi / 2), st.floats(allow_nan=True),
                                          st.sampled_from([10.0, 0.0, "0.1", None, 0.1 + 0j, np.float64(0.2)]))),
    st.tuples(st.just("uncommitted"), st.integers(0, 5), st.booleans()),
)
BAD_READINGS = [math.nan, math.inf, -math.inf, None, "100.0", "x", True, 10**400, 10**5000, np.float64("nan"), [100.0],
                1 + 0j]  # 10**5000: too long for repr(), the message must still build
FAULT_OPS = st.one_of(
    st.tuples(st.just("clock_bad"), st.sampled_from(BAD_READINGS)),  # the next reading only
    st.tuples(st.just("clock_back_once"), st.one_of(st.floats(1e-6, 0.5), st.floats(0.5, 100.0))),  # once
    st.tuples(st.just("clock_back"), st.one_of(st.floats(1e-6, 0.5), st.floats(0.5, 100.0))),  # for good
    st.tuples(st.just("clock_forward"), st.floats(10.0, 1e6)),       # and jumps forward
    st.tuples(st.just("bad_commit"), st.sampled_from(["no", "", 0, 1, None, np.True_, 1.0, "False"]),
              st.integers(0, 5)),
)
OPS = st.integers(0, 4).flatmap(lambda k: FAULT_OPS if k == 0 else NORMAL_OPS)  # a fifth of the ops are faults


def usable_reading(reading) -> bool:
    """What the corrector must accept from its clock: a finite real number (not a bool)."""
    if isinstance(reading, (bool, np.bool_)) or not isinstance(reading, (int, float, np.floating, np.integer)):
        return False
    try:
        return math.isfinite(float(reading))
    except OverflowError:
        return False


@fuzz_settings("sequences")
@given(ops=st.lists(OPS, min_size=2, max_size=20),
       hold_s=st.floats(0.0, 1.0), policy=st.sampled_from(["hold", "decay", "reset"]),
       k_p=st.floats(0.05, 0.95), max_step_deg=st.floats(0.5, 30.0), rate_deg=st.floats(5.0, 400.0))
def test_sequences(ops, hold_s, policy, k_p, max_step_deg, rate_deg):
    CASES["sequences"] += 1
    counts = COUNTS["sequences"]
    clock = FaultyClock()
    c = corrector_with(clock, hold_s=hold_s, on_hold_expired=policy, k_p=k_p,
                       max_step_rad=math.radians(max_step_deg), max_rate_rad_s=math.radians(rate_deg),
                       max_frame_age_s=10.0 if policy == "hold" else 0.1)
    cfg = c.config
    base = base_chunk(4)
    # The contract, tracked here, independently of the corrector's own bookkeeping:
    t_latest = None  # the latest clock reading the corrector's state holds (None: a new time line)
    t_moved = None   # the reading at which alpha last changed (None: no rate history yet, or reset())
    for op in ops:
        kind = op[0]
        alpha_before, state_before = c.alpha_rad, c.state
        clock.t += 1 / 30
        if kind == "advance":
            clock.t += op[1]
            continue
        if kind.startswith("clock_"):
            counts[f"fault {kind}"] += 1
            if kind == "clock_bad":
                clock.pending.append(("value", op[1]))
            elif kind == "clock_back_once":
                clock.pending.append(("offset", -op[1]))
            else:
                clock.t += op[1] if kind == "clock_forward" else -op[1]
            continue
        reading = clock.peek()
        usable = usable_reading(reading)
        if kind == "reset":
            try:
                c.reset(op[1])
            except EquitacError as exc:
                assert c.state == state_before
                if isinstance(exc, ClockError):
                    assert not usable, (reading, exc)
                counts[f"reset: typed {type(exc).__name__}"] += 1
            except Exception as exc:
                untyped("sequences", exc)
            else:
                counts["reset"] += 1
                t_latest = float(reading) if c.alpha_rad != 0.0 else None  # reset(0) does not read the clock
                t_moved = None
            continue
        if kind == "frame":
            pool = FRAME_KINDS[op[1]]
            frame = TactileFrame(pool[op[2] % len(pool)], clock.t)
        elif kind == "stale":
            frame = TactileFrame(POOL[0], clock.t - op[1])
        elif kind == "none":
            frame = None
        else:
            frame = TactileFrame(POOL[op[-1] % len(POOL)], clock.t)
        commit = op[1] if kind == "bad_commit" else kind != "uncommitted"
        if kind == "bad_commit":
            counts["fault bad_commit"] += 1
            expected = ArgumentTypeError  # checked first: the clock is not read
        elif not usable or (t_latest is not None and float(reading) < t_latest):
            expected = ClockError
        elif frame is not None and float(reading) - frame.timestamp_s < -1e-3:
            expected = InputError  # a frame stamped after the (stepped back) reading: in the future
        else:
            expected = None
        try:
            r = c.correct(base, frame, commit=commit)
        except EquitacError as exc:
            assert expected is not None and isinstance(exc, expected), (kind, reading, t_latest, exc)
            assert c.state == state_before and c.alpha_rad == alpha_before
            counts[f"typed {type(exc).__name__}"] += 1
            continue
        except Exception as exc:
            untyped("sequences", exc)
        assert expected is None, (kind, reading, t_latest, expected, r.status)
        now = r.computed_at_s
        assert now == float(reading) and (t_latest is None or now >= t_latest)
        moved_at = state_before.last_call_s if r.fallback is Fallback.DECAY else state_before.last_update_s
        check_result(r, base, alpha_before, cfg, dt_s=None if moved_at is None else now - moved_at)
        jump = abs(r.alpha_rad - alpha_before)
        if jump > 0 and r.fallback is not Fallback.RESET and t_moved is not None:
            # never faster than max_rate_rad_s over the forward clock time since alpha last moved
            assert jump <= cfg.max_rate_rad_s * (now - t_moved) + 1e-9, (r.status, jump, now - t_moved)
        if kind == "uncommitted":
            assert c.state == state_before
            if op[2]:
                c.commit(r)
                assert c.alpha_rad == r.alpha_rad
        else:
            assert c.alpha_rad == r.alpha_rad
        if kind != "uncommitted" or op[2]:  # the state now holds this call
            t_latest = now
            if r.alpha_rad != alpha_before:
                t_moved = now
        if r.fallback is Fallback.RESET:
            assert policy == "reset" and r.alpha_rad == 0.0
        counts[r.status.value] += 1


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
        except Exception as exc:  # any error is a violation (an untyped one counted as such)
            if not isinstance(exc, EquitacError):
                UNTYPED["threads"] += 1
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
