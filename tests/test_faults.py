"""Faults a robot meets over a trajectory, one test per finding of the fault fuzz (issue 11).

Each test names the finding it reproduces; each failed on the code before the
fix (refused frames snapped the wrist back, concurrent calls corrupted
estimates, bundles opened files outside themselves, ...).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import threading

import numpy as np
import pytest

from equitac_sdk import ActionChunk, CorrectionStatus, CorrectorConfig, TactileCorrector, TactileFrame
from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.correction.corrector import Fallback
from equitac_sdk.errors import (ChunkError, ColourOrderError, ConfigError, EquitacError, FrameShapeError,
                                InputError, KinematicsError, ModelFileError, ModelMetadataError, NonFiniteError)
from equitac_sdk.lru import SizeBoundedLRU
from fault_fixtures import (BACKGROUND, DEMO_FRAMES, Clock, base_chunk, chunk_yaw_offset_rad, corrector_at_alpha,
                            most_rotated_frame)


# -- 1. a refused frame must not snap the wrist back -----------------------------------------------
@pytest.mark.parametrize("fault", ["no_contact", "stale", "low_confidence", "no_frame", "implausible"])
def test_a_refused_frame_keeps_the_correction_already_applied(fault):
    clock = Clock()
    c = corrector_at_alpha(clock)
    alpha = c.alpha_rad
    base = base_chunk()
    clock.t += 1 / 30
    if fault == "no_contact":
        frame = TactileFrame(BACKGROUND, clock())
    elif fault == "stale":
        frame = TactileFrame(most_rotated_frame(), clock() - 1.0)
    elif fault == "low_confidence":  # a smeared contact: the estimator's confidence drops to ~0.3
        import cv2

        frame = TactileFrame(cv2.GaussianBlur(most_rotated_frame(), (21, 21), 0), clock())
    elif fault == "no_frame":
        frame = None
    else:  # a checkerboard floods the whole pad with "contact"
        board = ((np.indices(BACKGROUND.shape[:2]).sum(0) // 8) % 2 * 255).astype(np.uint8)
        frame = TactileFrame(np.repeat(board[..., None], 3, -1), clock())
    r = c.correct(base, frame)
    assert not r.applied and r.fallback is Fallback.HOLD, r.message
    assert r.alpha_rad == alpha == c.alpha_rad and "held" in r.message
    assert r.chunk is not base
    np.testing.assert_allclose(chunk_yaw_offset_rad(r.chunk, base), alpha, atol=1e-12)
    np.testing.assert_array_equal(r.chunk.T_world_tcp[:, :3, 3], base.T_world_tcp[:, :3, 3])


def test_the_base_chunk_object_comes_back_only_while_alpha_is_zero():
    clock = Clock()
    c = TactileCorrector.from_bundle(clock=clock)
    base = base_chunk()
    assert c.correct(base, TactileFrame(BACKGROUND, clock())).chunk is base
    c.reset(0.2)
    assert c.correct(base, TactileFrame(BACKGROUND, clock())).chunk is not base


def test_a_faulty_trajectory_never_moves_the_commanded_yaw_beyond_the_clamps():
    """1000 calls at 30 Hz mixing contact, lost contact, stale frames and no frames."""
    clock = Clock()
    c = TactileCorrector.from_bundle(clock=clock, hold_s=0.3, on_hold_expired="decay")
    cfg = c.config
    rng = np.random.default_rng(0)
    base = base_chunk(4)
    prev_alpha, prev_t = 0.0, None
    statuses = set()
    for k in range(1000):
        clock.t += 1 / 30
        u = rng.random()
        if u < 0.5:
            frame = TactileFrame(DEMO_FRAMES[(k // 50) % len(DEMO_FRAMES)], clock())
        elif u < 0.75:
            frame = TactileFrame(BACKGROUND, clock())
        elif u < 0.9:
            frame = TactileFrame(DEMO_FRAMES[0], clock() - 0.5)
        else:
            frame = None
        r = c.correct(base, frame)
        statuses.add(r.status)
        yaw = chunk_yaw_offset_rad(r.chunk, base)
        np.testing.assert_allclose(yaw, r.alpha_rad, atol=1e-9)
        step = abs(r.alpha_rad - prev_alpha)
        assert step <= cfg.max_step_rad + 1e-12, (k, r.status, step)
        if prev_t is not None and step > 0:
            assert step <= cfg.max_rate_rad_s * (clock() - prev_t) + 1e-9, (k, r.status, step)
        if step > 0:
            prev_t = clock()
        prev_alpha = r.alpha_rad
    assert {CorrectionStatus.APPLIED, CorrectionStatus.NO_CONTACT, CorrectionStatus.STALE_FRAME,
            CorrectionStatus.NO_FRAME} <= statuses


@pytest.mark.parametrize("policy", ["hold", "decay", "reset"])
def test_after_hold_s_without_a_trusted_frame_the_policy_decides(policy):
    clock = Clock()
    c = corrector_at_alpha(clock, hold_s=0.5, on_hold_expired=policy)
    alpha = c.alpha_rad
    base = base_chunk()
    results = []
    for _ in range(60):  # 2 s of lost contact at 30 Hz
        clock.t += 1 / 30
        results.append(c.correct(base, TactileFrame(BACKGROUND, clock())))
    early = [r for r in results if r.computed_at_s - results[0].computed_at_s < 0.4]
    assert all(r.alpha_rad == alpha and r.fallback is Fallback.HOLD for r in early)
    final = results[-1]
    if policy == "hold":
        assert final.alpha_rad == alpha and final.fallback is Fallback.HOLD
    elif policy == "reset":
        assert final.alpha_rad == 0.0 and any(r.fallback is Fallback.RESET for r in results)
        assert final.chunk is base
    else:
        alphas = np.array([alpha] + [r.alpha_rad for r in results])
        assert final.alpha_rad == 0.0 and final.chunk is base
        assert np.all(np.abs(np.diff(alphas)) <= c.config.max_rate_rad_s / 30 + 1e-12)
        assert any(r.fallback is Fallback.DECAY for r in results)


def test_contact_coming_back_within_hold_s_continues_from_the_held_correction():
    clock = Clock()
    c = corrector_at_alpha(clock)
    alpha = c.alpha_rad
    clock.t += 0.2
    c.correct(base_chunk(), TactileFrame(BACKGROUND, clock()))
    clock.t += 0.05
    r = c.correct(base_chunk(), TactileFrame(most_rotated_frame(), clock()))
    assert r.applied and abs(r.alpha_rad - alpha) <= c.config.max_step_rad + 1e-12


# -- 2. one caller at a time ----------------------------------------------------------------------
def test_concurrent_callers_get_the_estimates_a_single_caller_gets():
    c = TactileCorrector.from_bundle(min_confidence=0.0)
    frames = DEMO_FRAMES[:8]
    expected = [c.estimator.estimate(c.reconstructor.reconstruct(f)).alpha_t_rad for f in frames]
    c.reset()
    errors, out = [], []

    def worker(seed):
        rng = np.random.default_rng(seed)
        try:
            for _ in range(12):
                i = int(rng.integers(len(frames)))
                r = c.correct(base_chunk(4), frames[i])
                out.append((i, r))
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for i, r in out:
        assert r.applied
        assert r.alpha_t_rad == pytest.approx(expected[i], abs=1e-6)
        assert abs(r.residual_rad) <= c.config.max_step_rad + 1e-12
    # the states chain: each call saw the state the previous one left
    versions = sorted(r.state.version for _, r in out)
    assert versions == list(range(versions[0], versions[0] + len(out)))


def test_commit_of_a_result_computed_before_another_call_is_refused():
    from equitac_sdk.errors import ConcurrencyError

    c = TactileCorrector.from_bundle()
    r = c.correct(base_chunk(), most_rotated_frame(), commit=False)
    c.correct(base_chunk(), most_rotated_frame())
    with pytest.raises(ConcurrencyError, match="another call"):
        c.commit(r)


def test_wrapper_reports_are_per_thread():
    from equitac_sdk.adapters.generic import EquitacCallablePolicy

    c = TactileCorrector.from_bundle(max_frame_age_s=10.0)  # the threads queue on the lock on a loaded machine
    frames = {"contact": TactileFrame(most_rotated_frame()), "none": TactileFrame(BACKGROUND)}
    local = threading.local()
    wrapped = EquitacCallablePolicy(lambda: base_chunk(4), c,
                                    frame_source=lambda: TactileFrame(frames[local.kind].image))
    seen = {}

    def worker(kind):
        local.kind = kind
        for _ in range(5):
            wrapped()
            seen.setdefault(kind, set()).add(wrapped.last_reports[0].status)

    threads = [threading.Thread(target=worker, args=(k,)) for k in ("contact", "none")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert seen["none"] == {"no_contact"} and seen["contact"] == {"applied"}
    assert wrapped.last_reports == []  # this thread made no call


# -- 3. bundles cannot point outside themselves, and must be the files they were made with ----------
@pytest.fixture()
def bundle_copy(tmp_path):
    folder = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, folder)
    return folder


def edit_manifest(folder, **changes):
    path = folder / "bundle.json"
    raw = json.loads(path.read_text())
    raw.update(changes)
    path.write_text(json.dumps(raw))


@pytest.mark.parametrize("name", ["../x.onnx", "../../../etc/passwd", "/etc/passwd", "sub/estimator.onnx", "..", ""])
def test_bundle_file_names_must_be_plain_names(bundle_copy, name):
    edit_manifest(bundle_copy, estimator_file=name)
    with pytest.raises(ModelMetadataError, match="plain file name"):
        load_bundle(bundle_copy)


def test_a_symlink_out_of_the_bundle_is_refused(bundle_copy, tmp_path):
    outside = tmp_path / "outside.onnx"
    shutil.copyfile(bundle_copy / "estimator.onnx", outside)
    (bundle_copy / "estimator.onnx").unlink()
    os.symlink(outside, bundle_copy / "estimator.onnx")
    with pytest.raises(ModelFileError, match="outside the bundle folder"):
        load_bundle(bundle_copy)


def test_bit_flips_in_a_model_file_are_caught_before_it_runs(bundle_copy):
    path = bundle_copy / "estimator.onnx"
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(1)
    for i in rng.integers(0, len(data), 8):
        data[i] ^= 1 << int(rng.integers(8))
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="estimator.onnx.*does not match its manifest record"):
        load_bundle(bundle_copy)


def test_a_bundle_without_file_records_is_refused(bundle_copy):
    edit_manifest(bundle_copy, files={})
    with pytest.raises(ModelMetadataError, match="no size/sha256 record"):
        load_bundle(bundle_copy)


# -- 4. typed errors everywhere -------------------------------------------------------------------------
@pytest.mark.parametrize("content", [b"[]", b"null", b"1", b"\xff\xfe\x00garbage", b"[" * 100000 + b"]" * 100000,
                                     b'{"format_version": 2, "name": ' + b"[" * 5000 + b"]" * 5000 + b"}"])
def test_malformed_manifests_raise_one_typed_error(bundle_copy, content):
    (bundle_copy / "bundle.json").write_bytes(content)
    with pytest.raises(ModelMetadataError):
        load_bundle(bundle_copy)


def test_bad_bundle_paths_raise_typed_errors(tmp_path):
    with pytest.raises(ModelFileError):
        load_bundle(tmp_path / ("x" * 5000))
    with pytest.raises(ModelFileError):
        load_bundle(12)


def test_config_errors_are_config_errors_with_pydantics_message():
    with pytest.raises(ConfigError, match="k_p"):
        CorrectorConfig(k_p="fast")
    with pytest.raises(ConfigError, match="enabled"):
        CorrectorConfig(enabled="no")
    for field in ("max_step_rad", "max_rate_rad_s", "max_frame_age_s", "hold_s"):
        with pytest.raises(ConfigError, match=field):
            CorrectorConfig(**{field: math.inf})
        with pytest.raises(ConfigError, match=field):
            CorrectorConfig(**{field: math.nan})
    with pytest.raises(ConfigError, match="max_frame_age_s"):
        CorrectorConfig(max_frame_age_s=3600.0)
    with pytest.raises(ConfigError, match="on_hold_expired"):
        CorrectorConfig(on_hold_expired="snap")


@pytest.mark.parametrize("bad", [float("nan"), 10.0, 1e20, -2.0, [0.1], "0.1", None, True, 10**400])
def test_reset_validates_its_angle(bad):
    c = TactileCorrector.from_bundle()
    with pytest.raises(InputError):
        c.reset(bad)
    assert c.alpha_rad == 0.0


def test_chunk_constructors_raise_typed_errors():
    for bad in (["a"] * 6, [[0, 0, 0, 0, 0, 0], [1, 2]], np.array([[object()] * 6], dtype=object),
                [["x", 0, 0, 0, 0, 0]]):
        with pytest.raises(ChunkError):
            ActionChunk.from_pos_axis_angle(bad)
    with pytest.raises(ChunkError):
        ActionChunk(np.array([[["a"] * 4] * 4], dtype=object), [0.0])


def test_frames_raise_typed_errors():
    with pytest.raises(NonFiniteError):
        TactileFrame(BACKGROUND, 10**400)
    with pytest.raises(FrameShapeError, match="at least 16 px"):
        TactileFrame(np.random.default_rng(0).integers(0, 255, (3, 4, 3), dtype=np.uint8))


def test_joint_vectors_with_strings_raise_typed_errors():
    from equitac_sdk.correction.joint_space import correct_joint_chunk
    from equitac_sdk.kinematics import RobotKinematics

    kin = RobotKinematics.ur5()
    with pytest.raises(KinematicsError):
        kin.forward_kinematics(["a"] * 6)
    with pytest.raises(ChunkError):
        correct_joint_chunk(TactileCorrector.from_bundle(), kin, [["a"] * 6], BACKGROUND, np.zeros(6))
    with pytest.raises(ChunkError):
        ActionChunk.from_joint_positions([["a"] * 6], kin)


def test_tiny_metadata_pitch_is_a_metadata_error(tmp_path):
    onnx = pytest.importorskip("onnx")
    model = onnx.load(str(DEFAULT_BUNDLE / "reconstructor.onnx"))
    for prop in model.metadata_props:
        if prop.key == "mm_per_px":
            prop.value = "1e-12"
    onnx.save(model, str(tmp_path / "r.onnx"))
    from equitac_sdk.reconstruction import OnnxNormalReconstructor

    with pytest.raises(ModelMetadataError, match="mm_per_px"):
        OnnxNormalReconstructor(tmp_path / "r.onnx")


# -- 5. values that must be refused ---------------------------------------------------------------------
def test_bgr_frames_are_refused_with_a_colour_order_error():
    c = TactileCorrector.from_bundle()
    frame = most_rotated_frame()
    assert c.correct(base_chunk(), frame).applied
    with pytest.raises(ColourOrderError, match="BGR"):
        c.correct(base_chunk(), np.ascontiguousarray(frame[..., ::-1]))


def test_noise_and_checkerboard_frames_are_not_applied():
    c = TactileCorrector.from_bundle()
    rng = np.random.default_rng(0)
    h, w = BACKGROUND.shape[:2]
    board = ((np.indices((h, w)).sum(0) // 8) % 2 * 255).astype(np.uint8)
    for img in (np.repeat(board[..., None], 3, -1), rng.integers(0, 256, (h, w, 3), dtype=np.uint8)):
        try:
            r = c.correct(base_chunk(), img)
        except ColourOrderError:
            continue
        assert not r.applied, r.message


# -- 6. bounded caches ------------------------------------------------------------------------------------
def test_the_size_bounded_cache_evicts_least_recently_used():
    cache = SizeBoundedLRU(max_bytes=10_000)
    for k in range(50):
        cache.get_or_create(k, lambda: np.zeros(1000, np.uint8))
    assert cache.nbytes <= 10_000 and len(cache) == 10
    cache.get_or_create(40, lambda: pytest.fail("40 is cached"))


def test_many_frame_sizes_do_not_grow_the_reconstructor_without_bound():
    from equitac_sdk.reconstruction import OnnxNormalReconstructor

    rec = OnnxNormalReconstructor(DEFAULT_BUNDLE / "reconstructor.onnx", background=BACKGROUND,
                                  cache_max_bytes=2 * 2**20)
    for k in range(6, 40):
        rec.reconstruct(np.ascontiguousarray(np.resize(BACKGROUND, (3 * k, 4 * k, 3))))
    assert rec.cache_nbytes <= 2 * 2**20


# -- 7. joint space: no branch jumps -----------------------------------------------------------------------
def test_a_correction_that_needs_another_ik_branch_is_refused_and_the_previous_one_held(tmp_path):
    import re

    from equitac_sdk.correction.joint_space import correct_joint_chunk
    from equitac_sdk.kinematics import RobotKinematics, ur5_urdf_text

    # wrist 3 may turn only +-0.2 rad: a larger yaw correction cannot come from the wrist
    def narrow(m):
        return m.group(0).replace(m.group(1), 'lower="-0.2"').replace(m.group(2), 'upper="0.2"')

    urdf = re.sub(r'<joint name="wrist_3_joint".*?(lower="[^"]*").*?(upper="[^"]*")', narrow, ur5_urdf_text(),
                  flags=re.S)
    (tmp_path / "ur5.urdf").write_text(urdf)
    kin = RobotKinematics.from_urdf(tmp_path / "ur5.urdf")
    clock = Clock()
    c = TactileCorrector.from_bundle(clock=clock)
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    q = q0 + np.linspace(0, 0.05, 6)[:, None] * np.array([1.0, 0.3, -0.3, 0.2, 0.1, 0.0])
    frame = most_rotated_frame()
    statuses, alphas = [], []
    for _ in range(30):
        clock.t += 1 / 30
        out = correct_joint_chunk(c, kin, q, TactileFrame(frame, clock()), q0)
        statuses.append(out.status)
        alphas.append(out.alpha_rad)
        # whatever was sent reproduces base @ Rot_z(alpha) and never leaves the base branch
        T_sent = ActionChunk.from_joint_positions(out.q, kin).T_world_tcp
        T_base = ActionChunk.from_joint_positions(q, kin).T_world_tcp
        np.testing.assert_allclose(chunk_yaw_offset_rad(ActionChunk(T_sent, np.zeros(6)), ActionChunk(T_base, np.zeros(6))),
                                   out.alpha_rad, atol=2e-3)
        assert np.max(np.abs(np.asarray(out.q) - q)) <= abs(out.alpha_rad) + 0.2 + 1e-9
    assert "ik_refused" in statuses and "applied" in statuses
    assert max(abs(a) for a in alphas) <= 0.2 + 0.2  # held near the wrist's reach, no jump
    assert c.alpha_rad == alphas[-1]


def test_a_base_chunk_outside_the_limits_is_not_turned_onto_another_branch():
    from equitac_sdk.correction.joint_space import correct_joint_chunk
    from equitac_sdk.errors import JointLimitError
    from equitac_sdk.kinematics import RobotKinematics

    kin = RobotKinematics.ur5()
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    q = np.repeat(q0[None], 4, 0)
    q[:, 2] = kin.upper_limits_rad[2] + 0.1
    clock = Clock()
    c = TactileCorrector.from_bundle(clock=clock)
    out = correct_joint_chunk(c, kin, q, TactileFrame(most_rotated_frame(), clock()), q0)
    assert out.q is q and out.status == "ik_refused" and "outside the joint limits" in out.message
    c.reset(0.2)
    with pytest.raises(JointLimitError, match="outside the joint limits"):
        correct_joint_chunk(c, kin, q, TactileFrame(most_rotated_frame(), clock()), q0)


def test_all_errors_above_are_equitac_errors():
    from equitac_sdk.errors import ArgumentTypeError, ChunkIndexError, ChunkIndexTypeError, ClockError, FormatTypeError

    for cls in (ChunkError, ColourOrderError, ConfigError, FrameShapeError, InputError, KinematicsError,
                ModelFileError, ModelMetadataError, NonFiniteError, ClockError, ArgumentTypeError, FormatTypeError,
                ChunkIndexError, ChunkIndexTypeError):
        assert issubclass(cls, EquitacError)
