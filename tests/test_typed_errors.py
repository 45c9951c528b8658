"""Issue 21, the last untyped errors: each is a typed EquitacError that says what was expected, and changes nothing.

1. a corrector clock that reads NaN / Inf / None / a string is a ClockError (it disabled the stale check);
2. a clock that steps back is a ClockError, so alpha never moves faster than max_rate_rad_s (it moved 10 deg in
   0.01 s against a 1.2 deg bound);
3. complex, object and string arrays are refused (a complex chunk was taken with only a ComplexWarning);
4. non-string formats and bad chunk indices are typed (they were TypeError / IndexError / ValueError);
5. `commit` must be True or False (`commit="no"` was taken as True).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from equitac_sdk import ActionChunk, CorrectionStatus, TactileCorrector, TactileFrame
from equitac_sdk.errors import (ArgumentTypeError, ChunkError, ChunkIndexError, ChunkIndexTypeError, ClockError,
                                EquitacError, FormatTypeError, FrameDtypeError, InputError, NonFiniteError,
                                UnknownFormatError)
from equitac_sdk.tactile import NormalMap
from fault_fixtures import BACKGROUND, FaultyClock, base_chunk, most_rotated_frame

STAGES = TactileCorrector.from_bundle()  # onnx stages shared; one corrector (state) per test
FRAME = most_rotated_frame()
BAD_READINGS = [math.nan, math.inf, -math.inf, np.float64("nan"), None, "100.0", True, 10**400, [100.0], 1 + 0j]


def corrector(clock, **overrides) -> TactileCorrector:
    cfg = STAGES.config.model_copy(update=overrides) if overrides else STAGES.config
    return TactileCorrector(STAGES.reconstructor, STAGES.estimator, cfg, clock=clock, guard=STAGES.guard)


def moving(clock, calls: int = 3, **overrides) -> TactileCorrector:
    """A corrector whose alpha has started to move towards the most rotated demo frame's yaw."""
    c = corrector(clock, **overrides)
    for _ in range(calls):
        clock.t += 1 / 30
        assert c.correct(base_chunk(), TactileFrame(FRAME, clock.t)).applied
    assert c.alpha_rad != 0.0
    return c


# -- 1. a clock reading that is not a finite number -----------------------------------------------------------
@pytest.mark.parametrize("reading", BAD_READINGS, ids=repr)
def test_a_clock_reading_that_is_not_a_finite_number_is_a_clock_error_and_changes_nothing(reading):
    clock = FaultyClock()
    c = moving(clock)
    state = c.state
    for frame in (TactileFrame(FRAME, clock.t), None, FRAME):
        clock.pending.append(("value", reading))
        with pytest.raises(ClockError, match="expected monotonic seconds as a finite number"):
            c.correct(base_chunk(), frame)
        assert c.state == state
    clock.pending.append(("value", reading))
    with pytest.raises(ClockError):
        c.reset(0.2)  # a non-zero reset reads the clock (hold_s starts)
    assert c.state == state
    clock.t += 1 / 30  # the clock reads numbers again: the corrector goes on from where it was
    assert c.correct(base_chunk(), TactileFrame(FRAME, clock.t)).applied


def test_a_nan_clock_no_longer_lets_a_stale_frame_through():
    clock = FaultyClock()
    c = corrector(clock)
    frame = TactileFrame(FRAME, clock.t - 5.0)  # 5 s old: stale
    assert c.correct(base_chunk(), frame).status is CorrectionStatus.STALE_FRAME
    clock.pending.append(("value", math.nan))  # NaN - stamp is NaN, and NaN > max_frame_age_s is False
    with pytest.raises(ClockError):
        c.correct(base_chunk(), frame)
    assert c.alpha_rad == 0.0


def test_numpy_and_integer_clock_readings_are_fine():
    for reading in (np.float64(100.0), np.float32(100.0), np.int64(100), 100):
        clock = FaultyClock()
        clock.pending.append(("value", reading))
        r = corrector(clock).correct(base_chunk(), TactileFrame(FRAME, 100.0))
        assert r.applied and r.computed_at_s == 100.0 and type(r.computed_at_s) is float


# -- 2. a clock that steps back ---------------------------------------------------------------------------------
def test_a_clock_that_steps_back_is_refused_so_alpha_never_outruns_the_rate_bound():
    clock = FaultyClock()
    c = moving(clock)
    state, t_last = c.state, clock.t
    clock.t -= 10.0
    with pytest.raises(ClockError, match="went back"):
        c.correct(base_chunk(), TactileFrame(FRAME, clock.t))
    with pytest.raises(ClockError, match="went back"):
        c.correct(base_chunk(), None)  # refused frames read the clock too (the hold and decay count with it)
    assert c.state == state
    clock.t = t_last + 0.01  # forward again, 0.01 s after the last call
    r = c.correct(base_chunk(), TactileFrame(FRAME, clock.t))
    bound = c.config.max_rate_rad_s * 0.01  # 1.2 deg at 120 deg/s; before the fix alpha moved 10 deg here
    assert r.applied and r.limited and abs(r.alpha_rad - state.alpha_rad) <= bound + 1e-12


def test_a_reading_stepped_back_once_is_refused_and_the_next_one_continues():
    clock = FaultyClock()
    c = moving(clock)
    state = c.state
    clock.t += 1 / 30
    clock.pending.append(("offset", -1 / 30 - 1e-6))  # one reading 1 us before the last call
    with pytest.raises(ClockError):
        c.correct(base_chunk(), None)
    assert c.state == state
    assert c.correct(base_chunk(), TactileFrame(FRAME, clock.t)).applied


def test_the_same_reading_twice_is_fine_and_allows_no_motion():
    clock = FaultyClock()
    c = moving(clock)
    alpha = c.alpha_rad
    r = c.correct(base_chunk(), TactileFrame(FRAME, clock.t))  # the clock did not advance
    assert r.applied and r.limited and r.alpha_rad == alpha


def test_reset_starts_a_new_time_line():
    clock = FaultyClock()
    c = moving(clock)
    clock.t = 0.0  # another clock (a restarted simulation): earlier than everything recorded
    with pytest.raises(ClockError):
        c.correct(base_chunk(), TactileFrame(FRAME, clock.t))
    c.reset()
    assert c.correct(base_chunk(), TactileFrame(FRAME, clock.t)).applied
    clock.t = -50.0
    c.reset(0.3)  # reads the clock: -50 s starts the new time line
    clock.t = -60.0
    with pytest.raises(ClockError):
        c.correct(base_chunk(), TactileFrame(FRAME, clock.t))
    clock.t = -49.0
    assert c.correct(base_chunk(), TactileFrame(FRAME, clock.t)).applied


def test_a_clock_jumping_back_and_forth_never_moves_alpha_faster_than_max_rate_rad_s():
    """The contract as a property over a sequence, tracked here (not with the corrector's own bookkeeping)."""
    rng = np.random.default_rng(21)
    clock = FaultyClock()
    c = corrector(clock, hold_s=0.2, max_frame_age_s=10.0)
    cfg = c.config
    t_moved = t_latest = None
    refused = applied = 0
    for _ in range(150):
        u = rng.random()
        clock.t += 1 / 30 if u < 0.6 else -rng.uniform(0, 0.5) if u < 0.85 else rng.uniform(0, 3.0)
        alpha_before, state = c.alpha_rad, c.state
        frame = None if rng.random() < 0.2 else TactileFrame(FRAME if rng.random() < 0.8 else BACKGROUND, clock.t)
        try:
            r = c.correct(base_chunk(), frame)
        except ClockError:
            assert t_latest is not None and clock.t < t_latest and c.state == state
            refused += 1
            continue
        jump = abs(r.alpha_rad - alpha_before)
        assert jump <= cfg.max_step_rad + 1e-12
        if jump > 0 and t_moved is not None:
            assert jump <= cfg.max_rate_rad_s * (clock.t - t_moved) + 1e-9
        if jump > 0:
            t_moved = clock.t
        t_latest = clock.t
        applied += r.applied
    assert refused > 10 and applied > 10


# -- 3. complex, object and string arrays ---------------------------------------------------------------------------
def refuses(error, call, match=None):
    """call() raises `error` (matching `match`) and numpy warns about nothing (a dropped imaginary part)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        with pytest.raises(error, match=match):
            call()


def test_complex_object_and_string_chunks_are_refused_not_converted():
    chunk = base_chunk(3)
    T, g = chunk.to_matrices(), chunk.gripper
    for bad, what in ((T.astype(complex), "complex"), (T + 1e-9j, "complex"), (T.astype(complex).tolist(), "complex"),
                      (T.astype(object), "objects"), (T.astype(str), "strings")):
        before = np.array(bad, copy=True)
        refuses(ChunkError, lambda: ActionChunk.from_array(bad, "matrix"), f"{what}.*expected real numbers")
        refuses(ChunkError, lambda: ActionChunk(bad, g), what)
        np.testing.assert_array_equal(np.asarray(bad), before)  # untouched
    for gripper in (g + 0j, g.astype(object), [str(v) for v in g]):
        refuses(ChunkError, lambda: ActionChunk.from_array(T, "matrix", gripper), "gripper")
    p, q = chunk.to_pos_quat()
    refuses(ChunkError, lambda: ActionChunk.from_pos_quat(p + 0j, q), "position_m holds complex")
    refuses(ChunkError, lambda: ActionChunk.from_pos_quat(p, q.astype(str)), "quat holds strings")
    refuses(ChunkError, lambda: ActionChunk.from_pos_quat(p[:2], q), r"expected \(m, 3\) and \(m, 4\)")
    p6, r6 = chunk.to_pos_rot6d()
    refuses(ChunkError, lambda: ActionChunk.from_pos_rot6d(p6, r6.astype(object)), "rot6d holds")
    refuses(ChunkError, lambda: ActionChunk.from_pos_rot6d(p6, r6[:, :4]), r"\(m, 6\)")
    refuses(ChunkError, lambda: ActionChunk.from_array([[0.0] * 6, [10**400] + [0.0] * 5], "pos_axis_angle"))


def test_complex_frames_stamps_and_normal_maps_are_refused():
    refuses(FrameDtypeError, lambda: TactileFrame(FRAME.astype(np.complex64), 1.0), "uint8")
    refuses(InputError, lambda: TactileFrame.from_bgr(FRAME, np.complex128(100.0)), "timestamp_s")
    refuses(InputError, lambda: TactileFrame.from_bgr(FRAME, "100.0"), "timestamp_s")  # was a ValueError
    n = np.zeros((4, 4, 3), np.float32)
    n[..., 2] = 1.0
    mask = np.zeros((4, 4), bool)
    refuses(FrameDtypeError, lambda: NormalMap(n + 0j, mask, 0.1), "normals have dtype complex")
    refuses(FrameDtypeError, lambda: NormalMap(n.astype(object), mask, 0.1), "expected real numbers")
    refuses(FrameDtypeError, lambda: NormalMap(n.tolist(), mask, 0.1), "numpy.ndarray")  # was an AttributeError
    clock = FaultyClock()
    c = moving(clock)
    state = c.state
    refuses(FrameDtypeError, lambda: c.correct(base_chunk(), FRAME.astype(complex)), "uint8")
    assert c.state == state


def test_joint_chunks_and_seeds_are_refused_when_complex():
    from equitac_sdk.correction.joint_space import correct_joint_chunk
    from equitac_sdk.kinematics import RobotKinematics

    kin = RobotKinematics.ur5()
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    refuses(ChunkError, lambda: ActionChunk.from_joint_positions(q0[None] + 0j, kin), "complex")
    refuses(ChunkError, lambda: correct_joint_chunk(corrector(FaultyClock()), kin, q0[None] + 0j, FRAME, q0))
    chunk = ActionChunk.from_joint_positions(q0[None], kin)
    refuses(ChunkError, lambda: chunk.to_joint_positions(kin, q0 + 0j), "q_seed holds complex")


# -- 4. format names and chunk indices --------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", [["matrix"], None, 4, b"matrix", ("matrix",), np.array("matrix")], ids=repr)
def test_a_format_that_is_not_a_string_is_a_typed_format_error(fmt):
    chunk = base_chunk(3)
    for call in (lambda: ActionChunk.from_array(chunk.to_matrices(), fmt), lambda: chunk.to_array(fmt)):
        with pytest.raises(FormatTypeError, match="expected a format name, one of") as info:
            call()
        assert isinstance(info.value, (UnknownFormatError, TypeError))  # both handlers still catch it
    with pytest.raises(FormatTypeError, match="expected 'xyzw' or 'wxyz'"):
        chunk.to_pos_quat(fmt)
    with pytest.raises(FormatTypeError):
        ActionChunk.from_pos_quat(*chunk.to_pos_quat(), order=fmt)


def test_bad_chunk_indices_are_typed_and_name_the_valid_range():
    chunk = base_chunk(3)
    for index in ("a", 1.0, None, True, np.bool_(False), [0, 1], (0,), Ellipsis, slice(0.5, 2), slice("a", None)):
        with pytest.raises(ChunkIndexTypeError, match="expected") as info:
            chunk[index]
        assert isinstance(info.value, TypeError) and isinstance(info.value, IndexError)
    with pytest.raises(ChunkIndexError, match="-3 <= k < 3") as out_of_range:
        chunk[5]
    assert isinstance(out_of_range.value, IndexError) and not isinstance(out_of_range.value, TypeError)
    with pytest.raises(ChunkIndexError, match="-3 <= k < 3"):
        chunk[-4]
    with pytest.raises(ChunkIndexError, match="step 0"):
        chunk[::0]  # was a bare ValueError
    with pytest.raises(ChunkIndexError, match="selects no steps"):
        chunk[3:]  # a ChunkError before too, now one that says why
    T = chunk.T_world_tcp
    np.testing.assert_array_equal(chunk[np.int64(-1)].T_world_tcp, T[-1:])
    np.testing.assert_array_equal(chunk[1].gripper, chunk.gripper[1:2])
    np.testing.assert_array_equal(chunk[::-1].T_world_tcp, T[::-1])  # to the first step included
    np.testing.assert_array_equal(chunk[2::-2].T_world_tcp, T[2::-2])
    np.testing.assert_array_equal(chunk[1:10**30].T_world_tcp, T[1:])


def test_a_yaw_that_is_not_a_finite_real_number_is_typed():
    chunk = base_chunk(3)
    for yaw in ("0.1", None, 0.1j, [0.1], True):
        with pytest.raises(ArgumentTypeError, match="expected a real number"):
            chunk.turned_about_tcp_z(yaw)
    for yaw in (math.nan, math.inf, 10**400):
        with pytest.raises(NonFiniteError, match="expected a finite angle"):
            chunk.turned_about_tcp_z(yaw)
    np.testing.assert_allclose(chunk.turned_about_tcp_z(np.float32(0.25)).T_world_tcp,
                               chunk.turned_about_tcp_z(float(np.float32(0.25))).T_world_tcp)


# -- 5. commit must be True or False -------------------------------------------------------------------------------
@pytest.mark.parametrize("commit", ["no", "", 0, 1, None, np.True_, 1.0], ids=repr)
def test_commit_must_be_a_bool(commit):
    clock = FaultyClock()
    c = moving(clock)
    state = c.state
    clock.t += 1 / 30
    with pytest.raises(ArgumentTypeError, match="expected True or False") as info:
        c.correct(base_chunk(), TactileFrame(FRAME, clock.t), commit=commit)
    assert isinstance(info.value, TypeError)
    assert c.state == state  # "no" was read as True: the state moved
    r = c.correct(base_chunk(), TactileFrame(FRAME, clock.t), commit=False)
    assert r.applied and c.state == state


def test_an_int_too_long_to_print_still_gives_a_typed_error_with_a_message():
    huge = 10**5000  # repr() raises ValueError beyond 4300 digits: the message itself used to fail
    chunk = base_chunk(3)
    clock = FaultyClock()
    c = corrector(clock)
    clock.pending.append(("value", huge))
    for error, call in ((ChunkIndexError, lambda: chunk[huge]),
                        (NonFiniteError, lambda: chunk.turned_about_tcp_z(huge)),
                        (FormatTypeError, lambda: chunk.to_array(huge)), (NonFiniteError, lambda: c.reset(huge)),
                        (NonFiniteError, lambda: TactileFrame(FRAME, huge)),
                        (ClockError, lambda: c.correct(chunk, None))):
        with pytest.raises(error, match="an int of about 5000 digits"):
            call()


def test_the_new_errors_are_equitac_errors_with_their_builtins():
    for cls, bases in ((ClockError, (InputError, ValueError)), (ArgumentTypeError, (InputError, TypeError)),
                       (FormatTypeError, (UnknownFormatError, TypeError)),
                       (ChunkIndexError, (ChunkError, IndexError)),
                       (ChunkIndexTypeError, (ChunkIndexError, IndexError, TypeError))):
        assert issubclass(cls, EquitacError) and all(issubclass(cls, b) for b in bases), cls
