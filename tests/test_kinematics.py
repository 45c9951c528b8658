"""Kinematics layer: the shipped UR5 is the reference UR5, IK finds what FK made,
the TCP sits where TcpConfig says, and every bad input gets its typed error.

Real Pinocchio, real URDFs: the reference is example-robot-data's ur5_robot.urdf
(a dev dependency, installed by CI).
"""
from __future__ import annotations

import importlib.metadata
import math
import re
import threading

import numpy as np
import pinocchio as pin
import pytest
from equitac_sdk.errors import ConfigError

from equitac_sdk.errors import (
    ConfigError,
    EquitacError,
    IKError,
    JointLimitError,
    KinematicsError,
    NonFiniteError,
    RotationError,
)
from equitac_sdk.geometry import se3
from equitac_sdk.kinematics import TCP_FRAME_NAME, IKResult, RobotKinematics, TcpConfig, ur5_urdf_text

REFERENCE_URDF = "robots/ur_description/urdf/ur5_robot.urdf"
UR5_FRAMES = ("base_link", "base", "shoulder_link", "upper_arm_link", "forearm_link",
              "wrist_1_link", "wrist_2_link", "wrist_3_link", "ee_link", "tool0")


def reference_urdf_path():
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        pytest.fail("example-robot-data is not installed; it is a dev dependency "
                    "(pip install 'equitac-sdk[dev]' or example-robot-data==6.0.0)")
    hits = [f for f in files if str(f).replace("\\", "/").endswith(REFERENCE_URDF)]
    if not hits:
        pytest.fail(f"example-robot-data is installed but ships no {REFERENCE_URDF}")
    return hits[0].locate()


@pytest.fixture(scope="module")
def kin_tool0():
    return RobotKinematics.ur5(TcpConfig.identity())


@pytest.fixture(scope="module")
def kin_default():
    return RobotKinematics.ur5()


def random_q(kin, rng, n, margin_rad=0.0):
    return rng.uniform(kin.lower_limits_rad + margin_rad, kin.upper_limits_rad - margin_rad, size=(n, kin.nq))


def rotation_angle(R_a, R_b):
    """Angle (rad) of R_a^T R_b, accurate for small angles."""
    return float(np.linalg.norm(pin.log3(R_a.T @ R_b)))


# -- the shipped URDF ----------------------------------------------------------------------
def test_shipped_urdf_is_kinematic_only():
    text = re.sub(r"<!--.*?-->", "", ur5_urdf_text(), flags=re.S)  # comments may mention them
    for absent in ("package://", "<mesh", "<visual", "<collision", "<inertial"):
        assert absent not in text
    model = pin.buildModelFromXML(text)
    for name in UR5_FRAMES:
        assert model.existFrame(name), name


def test_fk_matches_example_robot_data_over_1000_configurations(kin_tool0):
    ref = pin.buildModelFromUrdf(str(reference_urdf_path()))
    ref_data = ref.createData()
    assert tuple(ref.names[1:]) == kin_tool0.joint_names
    np.testing.assert_array_equal(ref.lowerPositionLimit, kin_tool0.lower_limits_rad)
    np.testing.assert_array_equal(ref.upperPositionLimit, kin_tool0.upper_limits_rad)

    rng = np.random.default_rng(20240601)
    Q = random_q(kin_tool0, rng, 1000)
    T_ours = kin_tool0.forward_kinematics_batch(Q)
    ref_tool0 = ref.getFrameId("tool0")
    max_dp = max_dr = 0.0
    for q, T in zip(Q, T_ours):
        pin.forwardKinematics(ref, ref_data, q)
        T_ref = pin.updateFramePlacement(ref, ref_data, ref_tool0).homogeneous
        max_dp = max(max_dp, float(np.linalg.norm(T[:3, 3] - T_ref[:3, 3])))
        max_dr = max(max_dr, float(np.max(np.abs(T[:3, :3] - T_ref[:3, :3]))))
    print(f"FK vs example-robot-data, 1000 configs: max |dp| = {max_dp:.3g} m, max |dR| = {max_dr:.3g}")
    assert max_dp < 1e-6
    assert max_dr < 1e-9


def test_every_shared_frame_matches_the_reference(kin_tool0):
    ref = pin.buildModelFromUrdf(str(reference_urdf_path()))
    ref_data = ref.createData()
    rng = np.random.default_rng(7)
    for q in random_q(kin_tool0, rng, 20):
        pin.framesForwardKinematics(ref, ref_data, q)
        for name in UR5_FRAMES:
            T_ref = ref_data.oMf[ref.getFrameId(name)].homogeneous
            np.testing.assert_allclose(kin_tool0.frame_placement(q, name), T_ref, atol=1e-9, err_msg=name)


# -- the TCP -------------------------------------------------------------------------------
def test_tcp_offset_is_applied_on_the_right(kin_tool0):
    tcp = TcpConfig(translation_m=(0.01, -0.02, 0.17), rpy_rad=(0.3, -0.2, 1.1))
    kin = RobotKinematics.ur5(tcp)
    T_tool0_tcp = tcp.T_parent_tcp
    rng = np.random.default_rng(3)
    for q in random_q(kin, rng, 10):
        T_world_tool0 = kin_tool0.forward_kinematics(q)
        T_world_tcp = kin.forward_kinematics(q)
        np.testing.assert_allclose(T_world_tcp, T_world_tool0 @ T_tool0_tcp, atol=1e-12)
        # The left product is a different pose: the test would catch a swapped order.
        assert np.max(np.abs(T_world_tcp - T_tool0_tcp @ T_world_tool0)) > 1e-3


def test_tcp_parent_can_be_any_model_frame(kin_tool0):
    kin = RobotKinematics.ur5(TcpConfig.identity("wrist_3_link"))
    q = random_q(kin, np.random.default_rng(4), 1)[0]
    np.testing.assert_allclose(kin.forward_kinematics(q), kin.frame_placement(q, "wrist_3_link"), atol=1e-12)
    assert not np.allclose(kin.forward_kinematics(q), kin_tool0.forward_kinematics(q))


def test_tcp_rpy_follows_the_urdf_convention():
    roll, pitch, yaw = 0.4, -0.7, 1.3
    T = TcpConfig(translation_m=(0.0, 0.0, 0.0), rpy_rad=(roll, pitch, yaw)).T_parent_tcp
    Rx = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]])
    Ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
    np.testing.assert_allclose(T[:3, :3], se3.rot_z(yaw) @ Ry @ Rx, atol=1e-12)


def test_default_tcp_z_is_the_finger_normal_and_lies_out_along_the_flange_axis():
    T = TcpConfig().T_parent_tcp
    # Gel on the -y finger facing +y; TCP z points from the gel toward its camera (sensor z).
    np.testing.assert_allclose(T[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], [0.0, 0.0, 1.0], atol=1e-12)
    assert T[0, 3] == 0.0 and T[1, 3] == 0.0 and T[2, 3] > 0.05


def test_tcp_from_transform_round_trips():
    tcp = TcpConfig(translation_m=(0.01, 0.02, 0.2), rpy_rad=(0.1, 0.2, -0.3))
    back = TcpConfig.from_transform(tcp.T_parent_tcp, "tool0")
    np.testing.assert_allclose(back.T_parent_tcp, tcp.T_parent_tcp, atol=1e-12)


def test_tcp_config_rejects_bad_fields():
    with pytest.raises(ConfigError):
        TcpConfig(translation_m=(0.0, 0.0))
    with pytest.raises(ConfigError):
        TcpConfig(rpy_rad=(0.0, float("nan"), 0.0))
    with pytest.raises(ConfigError):
        TcpConfig(parent_frame="")
    with pytest.raises(ConfigError):
        TcpConfig(offset_m=(0, 0, 0))
    with pytest.raises(ConfigError, match="translation_m"):
        RobotKinematics.ur5({"translation_m": (0.0, float("inf"), 0.0)})
    with pytest.raises(ConfigError, match="TcpConfig"):
        RobotKinematics.ur5("tool0")


def test_unknown_tcp_parent_frame_lists_the_available_frames():
    with pytest.raises(KinematicsError, match="tool0") as err:
        RobotKinematics.ur5(TcpConfig.identity("gelsight_link"))
    assert "gelsight_link" in str(err.value) and "wrist_3_link" in str(err.value)


# -- inverse kinematics ----------------------------------------------------------------------
def well_conditioned_q(kin, rng, n, margin_rad=0.5, min_singular_value=0.05):
    """Random q within limits (minus a margin), away from singularities.

    Near a singularity (elbow stretched or folded, wrist aligned) a seed 0.2 rad
    off can sit on the other branch, and a joint limit close by can block the
    path; those cases are covered by test_ik_over_the_whole_joint_range.
    """
    data = kin.model.createData()
    fid = kin.model.getFrameId(TCP_FRAME_NAME)
    out = []
    while len(out) < n:
        q = random_q(kin, rng, 1, margin_rad)[0]
        J = pin.computeFrameJacobian(kin.model, data, q, fid, pin.LOCAL)
        if np.linalg.svd(J, compute_uv=False)[-1] >= min_singular_value:
            out.append(q)
    return np.array(out)


def test_ik_recovers_100_random_poses_from_noisy_seeds(kin_default):
    rng = np.random.default_rng(11)
    Q = well_conditioned_q(kin_default, rng, 100)
    T = kin_default.forward_kinematics_batch(Q)
    seeds = Q + rng.normal(0.0, 0.2, Q.shape)
    results = [kin_default.inverse_kinematics(T[i], seeds[i]) for i in range(len(Q))]
    n_ok = sum(r.success for r in results)
    max_pos = max(r.position_error_m for r in results)
    max_rot = max(r.rotation_error_rad for r in results)
    print(f"IK: {n_ok}/100 success, max position error {max_pos:.3g} m, max rotation error {max_rot:.3g} rad, "
          f"max iterations {max(r.iterations for r in results)}")
    for i, r in enumerate(results):
        assert isinstance(r, IKResult)
        assert r.success and r.within_limits, (i, r.message)
        assert r.position_error_m < 1e-5 and r.rotation_error_rad < 1e-4
        # The reported errors are the real ones.
        T_got = kin_default.forward_kinematics(r.q)
        assert np.linalg.norm(T_got[:3, 3] - T[i][:3, 3]) < 1e-5
        assert rotation_angle(T_got[:3, :3], T[i][:3, :3]) < 1e-4
        assert "converged" in r.message
    # Seeded from nearby joints, the solver stays on the seed's branch.
    assert sum(np.max(np.abs(r.q - q)) < 1e-4 for r, q in zip(results, Q)) >= 97


def test_ik_over_the_whole_joint_range(kin_default):
    rng = np.random.default_rng(12)
    Q = random_q(kin_default, rng, 200)
    T = kin_default.forward_kinematics_batch(Q)
    seeds = Q + rng.normal(0.0, 0.2, Q.shape)
    results = [kin_default.inverse_kinematics(T[i], seeds[i]) for i in range(len(Q))]
    assert sum(r.success for r in results) >= 194  # measured: ~0.3% fail near singularities / limits
    for r in results:
        assert r.success == (r.position_error_m <= 1e-7 and r.rotation_error_rad <= 1e-7 and r.within_limits)
        assert r.within_limits  # clip_to_limits is the default
        assert r.message


def test_unreachable_pose_reports_failure_without_raising(kin_default):
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]  # 2 m out; the UR5 reaches about 0.85 m
    r = kin_default.inverse_kinematics(T, np.zeros(6))
    assert not r.success
    assert r.position_error_m > 0.5
    assert "position error" in r.message and ("did not converge" in r.message or "stalled" in r.message)
    assert r.q.shape == (6,) and np.all(np.isfinite(r.q))
    with pytest.raises(IKError, match="position error"):
        kin_default.inverse_kinematics(T, np.zeros(6), raise_on_failure=True)


def test_ik_clips_to_joint_limits_or_reports_them(kin_tool0):
    # A pose reached with the elbow at 2.9 rad, near its +-pi limit, is found within the limits.
    q_ref = np.array([0.3, -1.2, 2.9, -1.0, -1.5, 0.2])
    T = kin_tool0.forward_kinematics(q_ref)
    r = kin_tool0.inverse_kinematics(T, q_ref + 0.05)
    assert r.success
    # Unclipped, a seed beyond the elbow limit is reported, not hidden.
    seed = q_ref.copy()
    seed[2] = 3.5
    r_free = kin_tool0.inverse_kinematics(kin_tool0.forward_kinematics(seed), seed, clip_to_limits=False)
    assert not r_free.within_limits and not r_free.success
    assert "elbow_joint" in r_free.message
    r_clip = kin_tool0.inverse_kinematics(kin_tool0.forward_kinematics(seed), seed)
    assert r_clip.within_limits
    assert r_clip.q[2] <= kin_tool0.upper_limits_rad[2]


def test_ik_chunk_seeds_each_step_from_the_previous_solution(kin_default):
    q0 = np.array([0.2, -1.3, 1.6, -1.8, -1.5, 0.3])
    # 40 steps, 2 rad in total per joint: far from q0 at the end, 0.05 rad per step.
    Q = q0 + np.linspace(0.0, 1.0, 40)[:, None] * np.array([1.0, 0.4, -0.8, 1.2, 0.9, 2.0])
    T = kin_default.forward_kinematics_batch(Q)
    results = kin_default.inverse_kinematics_chunk(T, q0)
    assert len(results) == 40 and all(r.success for r in results)
    # Same branch and same turn as the joint path that made the chunk.
    np.testing.assert_allclose(np.stack([r.q for r in results]), Q, atol=1e-5)


def test_ik_chunk_raises_on_request_naming_the_step(kin_default):
    q0 = np.array([0.2, -1.3, 1.6, -1.8, -1.5, 0.3])
    T = kin_default.forward_kinematics_batch(np.stack([q0, q0]))
    T[1, 0, 3] = 3.0
    results = kin_default.inverse_kinematics_chunk(T, q0)
    assert results[0].success and not results[1].success
    with pytest.raises(IKError, match="step 1 of 2"):
        kin_default.inverse_kinematics_chunk(T, q0, raise_on_failure=True)


# -- joint limits --------------------------------------------------------------------------
def test_joint_limits(kin_tool0):
    assert kin_tool0.nq == 6
    assert kin_tool0.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                     "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    np.testing.assert_allclose(kin_tool0.upper_limits_rad, [2 * math.pi] * 2 + [math.pi] + [2 * math.pi] * 3,
                               atol=1e-10)
    np.testing.assert_allclose(kin_tool0.lower_limits_rad, -kin_tool0.upper_limits_rad)
    q = np.zeros(6)
    assert kin_tool0.within_joint_limits(q)
    kin_tool0.check_joint_limits(q)
    q[2] = 3.3
    assert not kin_tool0.within_joint_limits(q)
    with pytest.raises(JointLimitError) as err:
        kin_tool0.check_joint_limits(q)
    msg = str(err.value)
    assert "elbow_joint" in msg and "3.3" in msg and "3.14159" in msg
    assert "shoulder_pan_joint" not in msg
    q[5] = -7.0
    with pytest.raises(JointLimitError, match="wrist_3_joint = -7"):
        kin_tool0.check_joint_limits(q)
    q_edge = kin_tool0.upper_limits_rad.copy()
    assert kin_tool0.within_joint_limits(q_edge)  # limits are inclusive


def test_limit_arrays_are_read_only(kin_tool0):
    with pytest.raises(ValueError):
        kin_tool0.lower_limits_rad[0] = 0.0


# -- bad inputs ------------------------------------------------------------------------------
@pytest.mark.parametrize("q, error", [
    (np.zeros(5), KinematicsError),
    (np.zeros(7), KinematicsError),
    (np.zeros((1, 6)), KinematicsError),
    ("abcdef", KinematicsError),
    (np.array([0, 0, np.nan, 0, 0, 0]), NonFiniteError),
    (np.array([0, 0, 0, np.inf, 0, 0]), NonFiniteError),
])
def test_bad_joint_vectors(kin_tool0, q, error):
    T = kin_tool0.forward_kinematics(np.zeros(6))
    for call in (kin_tool0.forward_kinematics, kin_tool0.within_joint_limits, kin_tool0.check_joint_limits,
                 lambda q_: kin_tool0.inverse_kinematics(T, q_)):
        with pytest.raises(error):
            call(q)


def test_bad_joint_batches(kin_tool0):
    with pytest.raises(KinematicsError, match=r"\(m, 6\)"):
        kin_tool0.forward_kinematics_batch(np.zeros(6))
    with pytest.raises(KinematicsError):
        kin_tool0.forward_kinematics_batch(np.zeros((3, 5)))
    bad = np.zeros((3, 6))
    bad[1, 4] = np.nan
    with pytest.raises(NonFiniteError, match=r"\(1, 4\)"):
        kin_tool0.forward_kinematics_batch(bad)


def test_bad_target_transforms(kin_tool0):
    q = np.zeros(6)
    good = kin_tool0.forward_kinematics(q)
    sheared = good.copy()
    sheared[0, 1] += 0.1
    bottom = good.copy()
    bottom[3, 0] = 1.0
    nan = good.copy()
    nan[1, 3] = np.nan
    mirrored = good.copy()
    mirrored[:3, 0] *= -1
    for T, error in ((sheared, RotationError), (bottom, RotationError), (mirrored, RotationError),
                     (np.eye(3), RotationError), (np.stack([good, good]), RotationError), (nan, NonFiniteError)):
        with pytest.raises(error):
            kin_tool0.inverse_kinematics(T, q)
    with pytest.raises(RotationError, match=r"\(m, 4, 4\)"):
        kin_tool0.inverse_kinematics_chunk(good, q)
    with pytest.raises(RotationError):
        kin_tool0.inverse_kinematics_chunk(np.stack([good, sheared]), q)


@pytest.mark.parametrize("options", [
    {"position_tol_m": 0.0}, {"rotation_tol_rad": -1.0}, {"max_iterations": 0}, {"max_iterations": 2.5},
    {"damping": -1e-3}, {"damping": float("nan")}, {"max_step_rad": 0.0},
])
def test_bad_ik_settings(kin_tool0, options):
    with pytest.raises(ConfigError):
        kin_tool0.inverse_kinematics(kin_tool0.forward_kinematics(np.zeros(6)), np.zeros(6), **options)


def test_bad_urdfs(tmp_path):
    with pytest.raises(KinematicsError, match="does not exist"):
        RobotKinematics.from_urdf(tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(KinematicsError):
        RobotKinematics.from_urdf(broken, TcpConfig.identity("a"))
    continuous = tmp_path / "continuous.urdf"
    continuous.write_text(
        "<robot name='c'><link name='a'/><link name='b'/>"
        "<joint name='j' type='continuous'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/></joint>"
        "</robot>"
    )
    with pytest.raises(KinematicsError, match="revolute"):
        RobotKinematics.from_urdf(continuous, TcpConfig.identity("b"))


def test_from_urdf_loads_the_reference_like_the_shipped_model(kin_default):
    kin = RobotKinematics.from_urdf(reference_urdf_path())
    q = random_q(kin, np.random.default_rng(5), 1)[0]
    np.testing.assert_allclose(kin.forward_kinematics(q), kin_default.forward_kinematics(q), atol=1e-9)


def test_typed_errors_share_the_sdk_base():
    for e in (KinematicsError, JointLimitError, IKError, NonFiniteError, RotationError, ConfigError):
        assert issubclass(e, EquitacError) and issubclass(e, ValueError)


# -- no side effects, threads ------------------------------------------------------------------
def test_inputs_are_not_modified(kin_default):
    rng = np.random.default_rng(6)
    Q = well_conditioned_q(kin_default, rng, 3)
    T = kin_default.forward_kinematics_batch(Q)
    q_seed = Q[0] + 0.1
    q_seed[2] = 10.0  # outside the limits: the solver clips its own copy
    copies = (Q.copy(), T.copy(), q_seed.copy())
    for a in (Q, T, q_seed):
        a.setflags(write=False)  # any in-place write would raise
    kin_default.forward_kinematics(Q[0])
    kin_default.forward_kinematics_batch(Q)
    kin_default.inverse_kinematics(T[0], q_seed)
    kin_default.inverse_kinematics_chunk(T, q_seed)
    kin_default.within_joint_limits(q_seed)
    for a, c in zip((Q, T, q_seed), copies):
        np.testing.assert_array_equal(a, c)
    # Outputs are new arrays, not views of internal buffers.
    A = kin_default.forward_kinematics(Q[0])
    A[:] = 0.0
    assert not np.allclose(kin_default.forward_kinematics(Q[0]), 0.0)
    r = kin_default.inverse_kinematics(T[0], Q[0])
    with pytest.raises(ValueError):
        r.q[0] = 1.0


def test_concurrent_calls_from_threads_agree_with_serial_ones(kin_default):
    rng = np.random.default_rng(8)
    Q = random_q(kin_default, rng, 200)
    expected = kin_default.forward_kinematics_batch(Q)
    out = [None] * 4
    def work(i):
        out[i] = np.stack([kin_default.forward_kinematics(q) for q in Q])
    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, expected)
