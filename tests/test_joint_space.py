"""Joint-space chunks: FK -> correct -> IK with the real UR5; a step IK refuses is never sent."""
import numpy as np
import pytest

from equitac_sdk import CorrectionStatus, TactileCorrector, TactileFrame
from equitac_sdk.bundle import DEFAULT_BUNDLE
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.joint_space import correct_joint_chunk
from equitac_sdk.errors import ChunkError
from equitac_sdk.kinematics import RobotKinematics, ur5_urdf_text


class Clock:
    t = 50.0

    def __call__(self):
        return self.t


@pytest.fixture(scope="module")
def frame():
    data = np.load(DEFAULT_BUNDLE / "demo_frames.npz")
    i = int(np.argmax(np.abs(data["yaws_rad"])))
    return data["frames"][i]


def joint_chunk(m=8):
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    return q0, q0 + np.linspace(0, 0.15, m)[:, None] * np.array([1.0, 0.3, -0.3, 0.2, 0.1, 0.0])


def test_joint_chunk_is_corrected_through_fk_and_ik(frame):
    kin = RobotKinematics.ur5()
    clock = Clock()
    corrector = TactileCorrector.from_bundle(clock=clock)
    q0, q = joint_chunk()
    out = correct_joint_chunk(corrector, kin, q, TactileFrame(frame, clock()), q0)
    assert out.applied and out.failed_steps == ()
    T_base = ActionChunk.from_joint_positions(q, kin).T_world_tcp
    T_new = ActionChunk.from_joint_positions(out.q, kin).T_world_tcp
    np.testing.assert_allclose(T_new, out.correction.chunk.T_world_tcp, atol=1e-5)
    np.testing.assert_allclose(T_new[:, :3, 3], T_base[:, :3, 3], atol=1e-5)  # rotation about the TCP only
    assert corrector.alpha_rad == out.correction.alpha_rad != 0.0


def test_a_step_outside_the_joint_limits_leaves_the_chunk_and_the_state_unchanged(frame, tmp_path):
    # A UR5 whose last wrist joint may barely move: the yaw correction needs it, so IK must refuse.
    urdf = ur5_urdf_text()
    import re

    def narrow(m):
        return m.group(0).replace(m.group(1), 'lower="-0.02"').replace(m.group(2), 'upper="0.02"')

    urdf = re.sub(r'<joint name="wrist_3_joint".*?(lower="[^"]*").*?(upper="[^"]*")', narrow, urdf, flags=re.S)
    path = tmp_path / "ur5_narrow.urdf"
    path.write_text(urdf)
    kin = RobotKinematics.from_urdf(path)
    assert kin.upper_limits_rad[-1] == pytest.approx(0.02)
    clock = Clock()
    corrector = TactileCorrector.from_bundle(clock=clock)
    q0, q = joint_chunk()
    out = correct_joint_chunk(corrector, kin, q, TactileFrame(frame, clock()), q0)
    assert not out.applied and out.q is q and len(out.failed_steps) > 0
    assert out.correction.status is CorrectionStatus.APPLIED  # the Cartesian correction was fine...
    assert corrector.alpha_rad == 0.0  # ...but was not committed
    assert "IK refused" in out.message and "unchanged" in out.message


def test_malformed_joint_chunks_raise(frame):
    kin = RobotKinematics.ur5()
    corrector = TactileCorrector.from_bundle()
    with pytest.raises(ChunkError, match=r"\(m, nq\)"):
        correct_joint_chunk(corrector, kin, np.zeros(6), frame, np.zeros(6))
