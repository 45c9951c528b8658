"""Layout guard: the frame turned back by its yaw estimate against the canonical field, whatever the press depth."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.corrector import CorrectionStatus, TactileCorrector
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.errors import ConfigError, FrameShapeError
from equitac_sdk.geometry.so2 import encode_double_angle, wrap_to_half_pi
from equitac_sdk.guards import FrameGuards, LayoutGuard, LayoutGuardConfig
from equitac_sdk.tactile import NormalMap

H, W, MPP = 240, 320, 0.059
#: bumps (x mm, y mm, height mm, sigma mm) in the object's frame: an asymmetric cluster, and another layout
CLUSTER = ((0.0, 0.0, 0.30, 0.8), (1.5, 0.5, 0.20, 0.5), (-1.0, 1.2, 0.15, 0.4), (0.6, -1.4, 0.25, 0.6))
OTHER = ((0.9, 0.8, 0.30, 0.6), (-1.3, -0.6, 0.30, 0.6), (1.5, -1.3, 0.2, 0.4), (-0.6, 1.6, 0.2, 0.5))


def bumps(layout, yaw_rad=0.0, shift_mm=(0.0, 0.0), depth=1.0, widen=1.0):
    """A press of a bump layout turned by yaw about the pad centre and slid by shift_mm; depth scales the heights
    and widen the widths (a firmer press: steeper and wider)."""
    cols, rows = np.meshgrid(np.arange(W), np.arange(H))
    x, y = (cols - (W - 1) / 2) * MPP - shift_mm[0], ((H - 1) / 2 - rows) * MPP - shift_mm[1]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    qx, qy = c * x + s * y, -s * x + c * y
    hgt, gqx, gqy = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
    for bx, by, a, sig in layout:
        sig = sig * widen
        g = depth * a * np.exp(-((qx - bx) ** 2 + (qy - by) ** 2) / (2 * sig * sig))
        hgt += g
        gqx += -g * (qx - bx) / sig ** 2
        gqy += -g * (qy - by) / sig ** 2
    gx, gy = c * gqx - s * gqy, s * gqx + c * gqy
    inside = hgt > 0.01
    gx, gy = np.where(inside, gx, 0.0), np.where(inside, gy, 0.0)
    n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return NormalMap(n.astype(np.float32), inside, MPP)


def yaw_estimate(alpha_t):
    return YawEstimate(double_angle=encode_double_angle(alpha_t), alpha_t_rad=alpha_t, confidence=1.0)


@pytest.fixture(scope="module")
def guard():
    return LayoutGuard(bumps(CLUSTER).normals[None], MPP, trained_on="cluster")


def test_the_reference_correlates_with_itself_and_a_deeper_wider_press_keeps_its_layout(guard):
    assert guard.registration.similarity(bumps(CLUSTER), 0.0) > 0.99
    for yaw_deg, shift, depth, widen in [(35.0, (0.6, -0.4), 1.6, 1.15), (-70.0, (-0.8, 0.3), 0.6, 0.9)]:
        nm = bumps(CLUSTER, math.radians(yaw_deg), shift, depth, widen)
        alpha = float(wrap_to_half_pi(-math.radians(yaw_deg)))
        assert guard.registration.similarity(nm, alpha) > 0.85
        assert guard.check_estimate(nm, yaw_estimate(alpha)) is None


def test_another_layout_is_refused_at_every_yaw(guard):
    nm = bumps(OTHER, math.radians(20.0))
    for a in np.radians(np.arange(-90.0, 90.0, 6.0)):
        v = guard.check_estimate(nm, yaw_estimate(float(a)))
        assert v is not None and v.status == "unknown_object" and v.score < guard.config.min_similarity
        assert "layout" in v.message and "cluster" in v.message


def test_grip_presses_are_references_of_their_own(guard):
    firm = bumps(CLUSTER, depth=2.2, widen=1.5)
    alone = guard.registration.similarity(firm, 0.0)
    with_grips = LayoutGuard(bumps(CLUSTER).normals[None], MPP, grip_presses=firm.normals[None])
    assert with_grips.registration.similarity(firm, 0.0) > 0.99 > alone
    assert with_grips.grip_presses == 1 and "1 grip presses" in with_grips.check_estimate(
        bumps(OTHER), yaw_estimate(0.0)).message


@settings(max_examples=15)
@given(seed=st.integers(0, 2 ** 31 - 1), alpha=st.floats(-math.pi / 2, math.pi / 2 - 1e-6))
def test_the_similarity_is_a_correlation_on_any_field(guard, seed, alpha):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(H, W, 3)).astype(np.float32)
    n[..., 2] = np.abs(n[..., 2]) + 0.5
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    nm = NormalMap(n, rng.random((H, W)) < 0.5, MPP)
    before = nm.normals.copy()
    s = guard.registration.similarity(nm, alpha)
    assert -1.0 <= s <= 1.0 and math.isfinite(s)
    np.testing.assert_array_equal(nm.normals, before)


def test_the_corrector_refuses_with_the_layout_guard_and_holds_the_correction(guard):
    class Rec:
        nm = bumps(CLUSTER, math.radians(30.0))

        def reconstruct(self, image):
            return self.nm

    class Est:
        def estimate(self, normal_map):
            return yaw_estimate(float(wrap_to_half_pi(-math.radians(30.0))))

    rec = Rec()
    corrector = TactileCorrector(rec, Est(), guard=FrameGuards([guard]))
    chunk, frame = ActionChunk.from_matrices(np.eye(4)[None]), np.zeros((H, W, 3), np.uint8)
    r = corrector.correct(chunk, frame)
    assert r.status is CorrectionStatus.APPLIED and "guard" in r.timings_ms
    alpha = corrector.alpha_rad
    rec.nm = bumps(OTHER, math.radians(30.0))
    r = corrector.correct(chunk, frame)
    assert r.status is CorrectionStatus.UNKNOWN_OBJECT and not r.applied and r.confidence == 1.0
    assert corrector.alpha_rad == alpha and r.residual_rad == 0.0  # held


def test_bad_settings_and_references_are_typed_errors():
    with pytest.raises(ConfigError):
        LayoutGuardConfig(min_similarity=1.5)
    with pytest.raises(FrameShapeError):
        LayoutGuard(np.zeros((H, W, 3), np.float32), MPP)
    with pytest.raises(FrameShapeError):
        LayoutGuard(bumps(CLUSTER).normals[None], MPP, grip_presses=np.zeros((1, 10, 10, 3), np.float32))


def test_a_rendered_key_at_other_presses_is_kept_and_a_screw_refused():
    """Taxim renders through the shipped reconstructor: the key pressed 0.3 mm lighter and deeper than its canonical
    frames (0.8 mm) at other yaws and offsets kept; the training screw refused at every yaw."""
    pytest.importorskip("taxim")
    from equitac_sdk.bench.angles.data import make_reconstructor
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, render_object_set
    from equitac_sdk.sim.renderer import TaximRenderer

    renderer = TaximRenderer(render_hw_px=(240, 320))
    canonical = canonical_set("key", n_frames=2, renderer=renderer, progress=False)
    rec = make_reconstructor(canonical.background, None, SIM_CONTACT_THRESHOLD_RGB_LEVELS)
    guard = LayoutGuard(np.stack([rec.reconstruct(f).normals for f in canonical.frames]), canonical.mm_per_px,
                        trained_on="key")
    for depth, yaw, offset in [(0.5, 1.1, (0.7, -0.3)), (1.1, -2.0, (-0.5, 0.6))]:
        nm = rec.reconstruct(render_object_set("key", [yaw], [offset], press_depth_mm=depth, renderer=renderer,
                                               progress=False).frames[0])
        assert guard.check_estimate(nm, yaw_estimate(float(wrap_to_half_pi(-yaw)))) is None, depth
    screw = rec.reconstruct(render_object_set("screw_train", [0.4], renderer=renderer, progress=False).frames[0])
    assert all(guard.check_estimate(screw, yaw_estimate(float(a))) is not None
               for a in np.radians(np.arange(-90.0, 90.0, 10.0)))


def test_the_guard_asks_which_object_not_how_exact_the_yaw_is(guard):
    """An estimate 5 deg off (the shipped key estimator reads a light press 6 deg off) is searched about within
    the window and kept; with no window the correlation at the estimate alone decides."""
    assert np.degrees(LayoutGuardConfig().yaw_offsets_rad()).round(6).tolist() == [0.0, 3.0, -3.0, 6.0, -6.0]
    nm = bumps(CLUSTER, math.radians(30.0), depth=0.7)
    off = float(wrap_to_half_pi(-math.radians(30.0) + math.radians(5.0)))
    strict = LayoutGuard(bumps(CLUSTER).normals[None], MPP, {"yaw_window_deg": 0.0, "min_similarity": 0.985})
    windowed = LayoutGuard(bumps(CLUSTER).normals[None], MPP, {"min_similarity": 0.985})
    assert strict.check_estimate(nm, yaw_estimate(off)) is not None
    assert windowed.check_estimate(nm, yaw_estimate(off)) is None


def test_the_translation_mode_widens_the_layout_guard_to_the_slides_it_corrects(guard):
    """A 4.5 mm slide lies beyond the guard's default 3.2 mm search (refused); SlipCorrector with the mode on
    searches as far as its shifter does, so the slid frame of the object is applied."""
    from equitac_sdk.correction.slip import SlipCorrector
    from equitac_sdk.estimation.pad_shift import PadShiftEstimator

    slid = bumps(CLUSTER, 0.4, (4.5, 1.0))
    alpha = float(wrap_to_half_pi(-0.4))
    assert guard.check_estimate(slid, yaw_estimate(alpha)) is not None
    wide = guard.widened(6.5)
    assert wide.config.max_shift_mm == 6.5 and wide.check_estimate(slid, yaw_estimate(alpha)) is None
    assert guard.widened(2.0) is guard

    class Rec:
        def reconstruct(self, image):
            return slid

    class Est:
        def estimate(self, normal_map):
            return yaw_estimate(alpha)

    base = TactileCorrector(Rec(), Est(), guard=FrameGuards([guard]))
    shifter = PadShiftEstimator(bumps(CLUSTER).normals[None], MPP, {"max_shift_mm": 6.5})
    off = SlipCorrector(base, shifter)  # the mode off: the guard as it is
    on = SlipCorrector(base, shifter, {"enabled": True, "max_shift_m": 0.007})
    assert off.guard is base.guard and on.guard.guards[0].config.max_shift_mm == 6.5
    chunk, frame = ActionChunk.from_matrices(np.eye(4)[None]), np.zeros((H, W, 3), np.uint8)
    assert off.correct(chunk, frame).status is CorrectionStatus.UNKNOWN_OBJECT
    assert on.correct(chunk, frame).status is CorrectionStatus.APPLIED
