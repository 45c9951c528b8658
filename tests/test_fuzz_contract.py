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

SlipCorrector (the translation mode, correction.slip) keeps its own contract over call
sequences (class slip, stages replaced by minimal deterministic doubles): the commanded
shift moves by at most max_shift_step_m per call and max_shift_rate_m_s times the time
since it last moved (a decay: since the previous call), |shift| <= max_shift_m, an
unobservable component never changes on an APPLIED call, holds / decay / reset as the
corrector's on_hold_expired says, the chunk is translated_in_tcp(yaw.chunk, shift).

Classes: frames, chunks, chunk_calls, configs, bundles, sequences, threads, slip. The profile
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
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.correction.slip import SlipCorrectionConfig, SlipCorrector, SlipStatus, translated_in_tcp
from equitac_sdk.errors import (ArgumentTypeError, ChunkError, ChunkIndexError, ChunkIndexTypeError, ClockError,
                                EquitacError, FormatTypeError, InputError, NonFiniteError, UnknownFormatError)
from equitac_sdk.estimation.pad_shift import PadShift, PadShiftConfig, sensor_to_tcp_m
from equitac_sdk.guards.layout import LayoutGuardConfig
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.tactile import NormalMap
from fault_fixtures import BACKGROUND, DEMO_FRAMES, Clock, FaultyClock, base_chunk, chunk_yaw_offset_rad

PROFILE = os.environ.get("EQUITAC_FUZZ_PROFILE", "ci")
EXAMPLES = {  # cases per class
    "ci": dict(frames=60, chunks=150, chunk_calls=150, configs=150, bundles=25, sequences=40, threads=4, slip=150),
    "fuzz": dict(frames=6000, chunks=6000, chunk_calls=3000, configs=6000, bundles=800, sequences=2500,
                 threads=300, slip=2000),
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
CONFIG_MODELS = [CorrectorConfig, RunnerConfig, ContactMaskConfig, JointSpaceConfig, SlipCorrectionConfig, PadShiftConfig,
                 LayoutGuardConfig]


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


# -- slip: the translation mode (correction.slip) over sequences of calls -----------------------------------
# Test doubles for the three stages (they stand in for no hardware): minimal and deterministic. The pixels
# select the contact (the frame memo compares pixels); the estimate is fixed; the shifter hands back the
# PadShift the sequence chose for this call.
SLIP_CONTACT = np.zeros((24, 32, 3), np.uint8)       # contact on the pad's middle quarter
SLIP_NO_CONTACT = np.full((24, 32, 3), 255, np.uint8)  # no contact: the yaw refuses (NO_CONTACT)


class SlipReconstructor:
    def reconstruct(self, image):
        h, w = image.shape[:2]
        n = np.zeros((h, w, 3), np.float32)
        n[..., 2] = 1.0
        mask = np.zeros((h, w), bool)
        if image[0, 0, 0] == 0:
            mask[h // 4:3 * h // 4, w // 4:3 * w // 4] = True
        return NormalMap(n, mask, 0.06)


class SlipEstimator:
    def estimate(self, normal_map):
        return YawEstimate(double_angle=np.array([math.cos(-0.6), math.sin(-0.6)]) * 0.9, alpha_t_rad=0.3,
                           confidence=0.9)


class SlipShifter:
    def __init__(self, config: PadShiftConfig):
        self.config = config  # yaw_sign and sensor_yaw_in_tcp_rad: the mapping SlipCorrector reads
        self.next: PadShift | None = None

    def estimate(self, normal_map, alpha_t_rad):
        return self.next


def slip_pad_shift(d_mm, major_rad: float, observable, match: float, cfg: PadShiftConfig) -> PadShift:
    """A PadShift as pad_shift reports one: principal axes major, major + pi/2; only observable components."""
    axes = np.array([major_rad, (major_rad + math.pi) % math.pi - math.pi / 2])  # minor in [-pi/2, pi/2)
    obs = np.array(observable, bool)
    u = np.stack([np.cos(axes), np.sin(axes)], -1)
    along = np.where(obs, u @ np.asarray(d_mm, np.float64), 0.0)
    d = u.T @ along
    return PadShift(shift_sensor_mm=d, shift_tcp_m=sensor_to_tcp_m(d, cfg.yaw_sign, cfg.sensor_yaw_in_tcp_rad),
                    axes_rad=axes, observable=obs, shift_along_axes_mm=along, width_mm=np.where(obs, 0.2, np.inf),
                    ambiguity=np.zeros(2), in_hand_yaw_rad=-0.3, match=float(match))


def slip_outcome(r) -> tuple[SlipStatus, bool]:
    """(SlipStatus, whether a clamp cut the step) of a SlipCorrectionResult (slip_status / shift_limited once the
    result is a CorrectionResult, whose status and limited are the yaw's)."""
    return getattr(r, "slip_status", r.status), bool(getattr(r, "shift_limited", r.limited))


def slip_states(slip) -> tuple:
    """(the yaw's CorrectorState, the SlipState): what a refused call leaves as it was."""
    yaw = getattr(slip, "corrector", slip)  # the wrapped corrector, or SlipCorrector as a TactileCorrector
    return yaw.state, getattr(slip, "slip_state", None) or slip.state


def axes_in_tcp(pad_shift: PadShift, cfg: PadShiftConfig) -> np.ndarray:
    """(2, 2) the pad_shift's axes as unit vectors in the TCP frame (rows), independently of slip.py."""
    u = np.stack([np.cos(pad_shift.axes_rad), np.sin(pad_shift.axes_rad)], -1)
    return sensor_to_tcp_m(u * 1e3, cfg.yaw_sign, cfg.sensor_yaw_in_tcp_rad)[:, :2]


SLIP_KINDS = ["good", "good", "good", "one", "one", "unobservable", "low_match", "none", "stale", "no_contact",
              "future", "clock_back", "reset"]
SLIP_DT = st.one_of(st.just(0.0), st.floats(0.0, 0.05), st.floats(0.05, 1.0), st.floats(1.0, 1e4))
SLIP_MM = st.one_of(st.floats(-5.0, 5.0), st.floats(-50.0, 50.0), st.floats(-1e12, 1e12),  # beyond max_shift_m
                    st.sampled_from([0.0, 1e-300, -1e-9, 1e200]))
SLIP_OPS = st.tuples(st.sampled_from(SLIP_KINDS), SLIP_DT, SLIP_MM, SLIP_MM,
                     st.floats(-math.pi / 2, math.pi / 2, exclude_max=True),  # the contact's major axis, sensor
                     st.floats(0.0, 1.0),                                     # where the match lies
                     st.booleans())                                           # "one": which axis is observable
SLIP_CONFIGS = st.builds(  # anywhere within the validated bounds, often where the clamps bind (a disc one step
    SlipCorrectionConfig, enabled=st.sampled_from([True] * 9 + [False]),  # reaches, a gain near 1, the top rate)
    k_p=st.one_of(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True), st.floats(0.8, 1.0, exclude_max=True)),
    max_shift_step_m=st.one_of(st.floats(0.0, 0.01, exclude_min=True), st.just(0.01)),
    max_shift_rate_m_s=st.one_of(st.floats(0.0, 0.1, exclude_min=True), st.just(0.1)),
    max_shift_m=st.one_of(st.floats(0.0, 0.02, exclude_min=True), st.floats(1e-5, 2e-3)),
    min_match=st.floats(-1.0, 1.0))


@fuzz_settings("slip")
@given(ops=st.lists(SLIP_OPS, min_size=1, max_size=30), slip_cfg=SLIP_CONFIGS,
       policy=st.sampled_from(["hold", "decay", "reset"]), hold_s=st.one_of(st.just(0.0), st.floats(0.0, 2.0)),
       yaw_enabled=st.sampled_from([True] * 9 + [False]), yaw_sign=st.sampled_from([1, -1]),
       sensor_turn=st.floats(-math.pi, math.pi), m=st.integers(1, 6), chunk_yaw=st.floats(-math.pi, math.pi))
def test_slip(ops, slip_cfg, policy, hold_s, yaw_enabled, yaw_sign, sensor_turn, m, chunk_yaw):
    """SlipCorrector's contract (slip.py's docstring), tracked here independently of its bookkeeping."""
    CASES["slip"] += 1
    counts = COUNTS["slip"]
    clock = Clock()
    ycfg = CorrectorConfig(enabled=yaw_enabled, hold_s=hold_s, on_hold_expired=policy, max_frame_age_s=0.5,
                           yaw_sign=yaw_sign)
    pcfg = PadShiftConfig(yaw_sign=yaw_sign, sensor_yaw_in_tcp_rad=sensor_turn)
    shifter = SlipShifter(pcfg)
    slip = SlipCorrector(TactileCorrector(SlipReconstructor(), SlipEstimator(), ycfg, clock=clock), shifter, slip_cfg)
    cfg = slip_cfg
    base = base_chunk(m, chunk_yaw)
    T0, g0 = base.T_world_tcp.copy(), base.gripper.copy()
    shift = np.zeros(2)                    # the commanded shift, as the contract says it must be now
    t_prev = t_moved = t_trusted = None    # previous call, last change of the shift, last applied slip (clock s)
    for kind, dt, dx, dy, major, where, which in ops:
        clock.t += dt
        if kind == "reset":
            slip.reset()  # a new grasp: the shift back to 0, a new time line
            assert not slip.shift_m.any() and slip_states(slip)[1].last_call_s is None
            shift, t_prev, t_moved, t_trusted = np.zeros(2), None, None, None
            counts["reset"] += 1
            continue
        observable = {"unobservable": (False, False), "one": (which, not which)}.get(kind, (True, True))
        lo = max(cfg.min_match, -1.0)
        match = (-1.0 + where * (lo + 1.0) * (1 - 1e-9) if kind == "low_match"  # below min_match (if it can be)
                 else lo + where * (1.0 - lo))
        shifter.next = ps = slip_pad_shift((dx, dy), major, observable, match, pcfg)
        ps_before = [np.array(a, copy=True) for a in (ps.shift_sensor_mm, ps.shift_tcp_m, ps.axes_rad, ps.observable)]
        image = SLIP_NO_CONTACT if kind == "no_contact" else SLIP_CONTACT
        image_before = image.copy()
        now = clock.t
        expected_error: type | None = None
        if kind == "none":
            frame = None
        elif kind == "stale":
            frame = TactileFrame(image, now - 0.5 - max(dt, 1e-3))
        elif kind == "future":
            frame = TactileFrame(image, now + 0.01 + dt)  # in the future: refused (a disabled yaw reads no frame)
            expected_error = InputError if yaw_enabled else None
        else:
            frame = TactileFrame(image, now)
        if kind == "clock_back" and t_prev is not None:  # a reading before the latest call: refused, nothing changes
            clock.t, expected_error = t_prev - 1e-6 - dt, ClockError
        states_before = slip_states(slip)
        try:
            r = slip.correct(base, frame)
        except EquitacError as exc:
            assert expected_error is not None and isinstance(exc, expected_error), (kind, exc)
            assert slip_states(slip) == states_before
            counts[f"typed {type(exc).__name__}"] += 1
            clock.t = now
            continue
        except Exception as exc:
            untyped("slip", exc)
        finally:
            np.testing.assert_array_equal(base.T_world_tcp, T0)  # nothing passed in is modified
            np.testing.assert_array_equal(base.gripper, g0)
            np.testing.assert_array_equal(image, image_before)
            for a, b in zip((ps.shift_sensor_mm, ps.shift_tcp_m, ps.axes_rad, ps.observable), ps_before):
                np.testing.assert_array_equal(a, b)
        status, limited = slip_outcome(r)
        assert expected_error is None, (kind, status)
        assert r.yaw.computed_at_s == now
        yaw_applied = yaw_enabled and kind in ("good", "one", "unobservable", "low_match", "clock_back")
        assert r.yaw.applied == yaw_applied, (kind, r.yaw.status)
        if not cfg.enabled:
            expected = SlipStatus.DISABLED
        elif not yaw_applied:
            expected = SlipStatus.YAW_REFUSED
        elif not any(observable):
            expected = SlipStatus.UNOBSERVABLE
        elif match < cfg.min_match:
            expected = SlipStatus.LOW_MATCH
        else:
            expected = SlipStatus.APPLIED
        assert status is expected, (kind, status, expected)
        new, old = r.shift_m, shift
        assert new.shape == (2,) and not new.flags.writeable and np.all(np.isfinite(new))
        np.testing.assert_array_equal(slip.shift_m, new)
        np.testing.assert_array_equal(r.step_m, new - old)
        move = float(np.hypot(*(new - old)))
        assert float(np.hypot(*new)) <= cfg.max_shift_m + 1e-12, (kind, new)  # |shift| <= max_shift_m, always
        if expected is SlipStatus.APPLIED:
            assert r.pad_shift is ps
            assert move <= cfg.max_shift_step_m + 1e-12, (move, cfg.max_shift_step_m)
            if move > 0 and t_moved is not None:  # no faster than max_shift_rate_m_s since it last moved
                assert move <= cfg.max_shift_rate_m_s * (now - t_moved) + 1e-12, (move, now - t_moved)
            axes = axes_in_tcp(ps, pcfg)
            for i in np.flatnonzero(~ps.observable):  # an unobservable component is held, never guessed
                assert abs(float(axes[i] @ (new - old))) <= 1e-14, (kind, axes[i], new - old)
            if not limited:  # an unclamped step is the proportional one towards the (clipped) slip
                target = np.asarray(ps.shift_tcp_m[:2], np.float64)
                target = target * min(1.0, cfg.max_shift_m / max(float(np.hypot(*target)), 1e-300))
                obs = axes[ps.observable]
                np.testing.assert_allclose(new - old, cfg.k_p * (obs.T @ (obs @ (target - old))), rtol=1e-9,
                                           atol=1e-15)
        else:
            held_for = math.inf if t_trusted is None else now - t_trusted
            if not old.any() or held_for <= hold_s or policy == "hold" or expected is SlipStatus.DISABLED:
                np.testing.assert_array_equal(new, old)  # held (a refused yaw, no slip measured, within hold_s)
            elif policy == "reset":
                assert not new.any()  # the one documented drop (on_hold_expired='reset', the caller's choice)
            else:  # decay: towards 0 along itself, within the clamps, no faster than since the previous call
                bound = cfg.max_shift_step_m if t_prev is None else min(cfg.max_shift_step_m,
                                                                        cfg.max_shift_rate_m_s * (now - t_prev))
                assert move <= bound + 1e-12, (move, bound)
                norm_old, norm_new = float(np.hypot(*old)), float(np.hypot(*new))
                assert norm_new == pytest.approx(max(norm_old - bound, 0.0), abs=2e-12)
                np.testing.assert_allclose(new, old * (norm_new / norm_old), atol=2e-12)
        # the chunk sent: the yaw's chunk translated by the commanded shift, always
        expected_chunk = translated_in_tcp(r.yaw.chunk, new)
        np.testing.assert_array_equal(r.chunk.T_world_tcp, expected_chunk.T_world_tcp)
        np.testing.assert_array_equal(r.chunk.gripper, base.gripper)
        if not new.any():
            assert r.chunk is r.yaw.chunk
        if move > 0:
            t_moved = now
        if expected is SlipStatus.APPLIED:
            t_trusted = now
        shift, t_prev = np.array(new), now
        counts[status.value] += 1
