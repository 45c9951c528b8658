"""Guards: contact axes and features are rotation-invariant, signatures tell objects apart, backgrounds are checked."""
import math
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.bundle import BundleManifest
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.corrector import CorrectionStatus, TactileCorrector
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.geometry.contact_axes import mask_axis, normal_axis
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns
from equitac_sdk.guards import (BackgroundCheckGuard, BackgroundMismatchError, BackgroundMismatchWarning, FrameGuards,
                                ObjectSignature, UnknownObjectGuard, WholeFrameContactGuard,
                                check_reconstructor_background, compare_background, fit_signature)
from equitac_sdk.guards.contact_features import FEATURE_NAMES, contact_features
from equitac_sdk.reconstruction import OnnxNormalReconstructor
from equitac_sdk.reconstruction.gradients import gradients_to_normals
from equitac_sdk.tactile import NormalMap

DATA = Path(__file__).resolve().parent / "data" / "gelsight_mini"
MM = 0.0634


def height_map_normals(z, threshold=0.02):
    """(H, W) height (px units) -> NormalMap: normals from image gradients, contact where z > threshold."""
    gy, gx = np.gradient(z.astype(np.float64))
    return NormalMap(gradients_to_normals(gx, gy), z > threshold * z.max(), MM)


def ridge(n=96, angle_rad=0.0, width=4.0, length=30.0, height=3.0, shift=(0.0, 0.0)):
    """A stick pressed at angle_rad (sensor frame, CCW, y up) on an n x n pad."""
    v, u = np.mgrid[0:n, 0:n].astype(np.float64)
    x, y = u - (n - 1) / 2 - shift[0], -(v - (n - 1) / 2) - shift[1]
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    along, across = c * x + s * y, -s * x + c * y
    return height * np.exp(-0.5 * (across / width) ** 2) * np.exp(-0.5 * (np.maximum(np.abs(along) - length, 0) / 3) ** 2)


def dome(n=96, radius=14.0, height=3.0, shift=(0.0, 0.0)):
    v, u = np.mgrid[0:n, 0:n].astype(np.float64)
    r2 = (u - (n - 1) / 2 - shift[0]) ** 2 + (v - (n - 1) / 2 - shift[1]) ** 2
    return height * np.clip(1 - r2 / radius ** 2, 0, None) ** 1.5


@settings(max_examples=30, deadline=None)
@given(st.floats(-math.pi / 2, math.pi / 2 - 1e-3))
def test_a_stick_turned_by_theta_has_its_mask_axis_at_theta_and_its_normals_across_it(theta):
    nm = height_map_normals(ridge(angle_rad=theta))
    m_axis, elongation = mask_axis(nm.contact_mask)
    n_axis, coherence = normal_axis(nm.normals, nm.contact_mask)
    assert abs(wrap_to_half_pi(m_axis - theta)) < math.radians(3) and elongation > 0.5
    assert abs(wrap_to_half_pi(n_axis - theta - math.pi / 2)) < math.radians(3) and coherence > 0.6


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 3), st.floats(-0.6, 0.6))
def test_contact_features_do_not_change_when_the_contact_turns_by_quarter_turns(k, theta):
    nm = height_map_normals(ridge(angle_rad=theta, shift=(3.0, -2.0)))
    turned_n = rotate_field_quarter_turns(nm.normals, k)
    turned_m = np.rot90(nm.contact_mask, k).copy()
    np.testing.assert_allclose(contact_features(turned_n, turned_m, MM), contact_features(nm.normals, nm.contact_mask,
                                                                                          MM), atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 60), st.integers(0, 60), st.floats(-0.6, 0.6))
def test_contact_features_do_not_depend_on_where_the_contact_sits_on_the_pad(row, col, theta):
    """The features are computed on the contact's bounding box: placing it anywhere, borders included, changes nothing."""
    nm = height_map_normals(ridge(n=64, angle_rad=theta, length=14.0))
    pad_n = np.zeros((124, 124, 3), np.float32)
    pad_n[..., 2] = 1.0
    pad_m = np.zeros((124, 124), bool)
    pad_n[row:row + 64, col:col + 64] = nm.normals
    pad_m[row:row + 64, col:col + 64] = nm.contact_mask
    np.testing.assert_allclose(contact_features(pad_n, pad_m, MM), contact_features(nm.normals, nm.contact_mask, MM),
                               rtol=1e-9, atol=1e-9)
    cut_m, cut_n = nm.contact_mask[28:, 28:].copy(), nm.normals[28:, 28:].copy()  # a contact cut by the map's edge
    assert cut_m.any() and cut_m[0].any()
    big_m = np.zeros((100, 100), bool)
    big_n = np.zeros((100, 100, 3), np.float32)
    big_n[..., 2] = 1.0
    big_m[row % 40:row % 40 + 36, col % 40:col % 40 + 36] = cut_m
    big_n[row % 40:row % 40 + 36, col % 40:col % 40 + 36] = cut_n
    np.testing.assert_allclose(contact_features(big_n, big_m, MM), contact_features(cut_n, cut_m, MM),
                               rtol=1e-9, atol=1e-9)                      # ... is the same contact inside a larger map


def test_features_are_in_physical_units_and_do_not_modify_their_inputs():
    nm = height_map_normals(dome())
    n0, m0 = nm.normals.copy(), nm.contact_mask.copy()
    f = dict(zip(FEATURE_NAMES, contact_features(nm.normals, nm.contact_mask, MM)))
    area_mm2 = nm.contact_mask.sum() * MM * MM
    assert f["log_area_mm2"] == pytest.approx(math.log(area_mm2))
    assert f["elongation"] < 0.05 and f["coherence"] < 0.1 and f["solidity"] > 0.95  # a round bump
    np.testing.assert_array_equal(nm.normals, n0)
    np.testing.assert_array_equal(nm.contact_mask, m0)


def test_a_signature_accepts_its_own_object_at_any_yaw_and_refuses_another():
    sig = fit_signature([height_map_normals(ridge(shift=s)) for s in ((0, 0), (2, 1), (-1, -2))], trained_on="stick")
    guard = UnknownObjectGuard(sig)
    for deg in (-80, -35, 10, 55, 89):
        assert guard.check(height_map_normals(ridge(angle_rad=math.radians(deg), shift=(1, -1)))) is None, deg
    verdict = guard.check(height_map_normals(dome()))
    assert verdict is not None and verdict.status == "unknown_object" and "stick" in verdict.message
    assert verdict.score > sig.threshold


def test_signatures_travel_in_the_bundle_manifest_and_are_validated():
    sig = fit_signature([height_map_normals(ridge())], trained_on="stick")
    m = BundleManifest(name="x", frame_hw_px=(96, 96), object_signature=sig)
    back = BundleManifest.model_validate_json(m.model_dump_json())
    assert back.object_signature == sig
    bad = sig.model_dump()
    bad["feature_names"] = list(reversed(bad["feature_names"]))
    with pytest.raises(ValueError, match="differ"):
        ObjectSignature.model_validate(bad)
    bad = sig.model_dump()
    bad["mean"] = bad["mean"][:-1]
    with pytest.raises(ValueError):
        ObjectSignature.model_validate(bad)


class FixedEstimator:
    def estimate(self, normal_map):
        return YawEstimate(double_angle=np.array([1.0, 0.0]), alpha_t_rad=0.2, confidence=0.9)


class MapReconstructor:
    def __init__(self, nm):
        self.nm = nm

    def reconstruct(self, image):
        return self.nm


def test_correct_returns_unknown_object_and_holds_the_correction():
    sig = fit_signature([height_map_normals(ridge())], trained_on="stick")
    rec = MapReconstructor(height_map_normals(ridge(angle_rad=0.3)))
    corrector = TactileCorrector(rec, FixedEstimator(), guard=FrameGuards([UnknownObjectGuard(sig)]))
    frame = np.zeros((96, 96, 3), np.uint8)
    chunk = ActionChunk.from_matrices(np.eye(4)[None])
    assert corrector.correct(chunk, frame).status is CorrectionStatus.APPLIED
    alpha = corrector.alpha_rad
    assert alpha != 0.0
    rec.nm = height_map_normals(dome())
    r = corrector.correct(chunk, frame)
    assert r.status is CorrectionStatus.UNKNOWN_OBJECT and not r.applied
    assert r.alpha_rad == alpha and corrector.alpha_rad == alpha and r.residual_rad == 0.0  # held, not reset


def test_whole_pad_contact_is_a_background_mismatch():
    full = NormalMap(np.dstack([np.zeros((32, 32, 2), np.float32), np.ones((32, 32), np.float32)]),
                     np.ones((32, 32), bool), MM)
    v = WholeFrameContactGuard().check(full)
    assert v.status == "background_mismatch" and "100%" in v.message
    corrector = TactileCorrector(MapReconstructor(full), FixedEstimator(), guard=WholeFrameContactGuard())
    r = corrector.correct(ActionChunk.from_matrices(np.eye(4)[None]), np.zeros((32, 32, 3), np.uint8))
    assert r.status is CorrectionStatus.BACKGROUND_MISMATCH and r.contact_fraction == 1.0
    with pytest.raises(ValueError):
        WholeFrameContactGuard(0.0)


def mini_background():
    return np.ascontiguousarray(cv2.imread(str(DATA / "background.png"))[..., ::-1])


def test_a_background_from_another_sensor_is_reported_at_set_up():
    rec = OnnxNormalReconstructor(DATA / "reconstructor_gelsight_mini.onnx")
    bg = mini_background()
    same = compare_background(rec.calibration_background_stats, bg)
    assert same.matches and max(abs(v) for v in same.mean_shift_levels) < 1e-6
    other = np.clip(bg.astype(int) + np.array([40, -5, 0]), 0, 255).astype(np.uint8)  # other LEDs / exposure
    with pytest.warns(BackgroundMismatchWarning, match="NOT match"):
        rec.set_background(other)
    assert rec.background_check is not None and not rec.background_check.matches
    v = BackgroundCheckGuard(rec).check(rec.reconstruct(bg))
    assert v is not None and v.status == "background_mismatch"
    with pytest.raises(BackgroundMismatchError):
        check_reconstructor_background(rec, other, strict=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec.set_background(bg)  # this sensor's own background: no warning
    assert rec.background_check.matches and BackgroundCheckGuard(rec).check(rec.reconstruct(bg)) is None
    np.testing.assert_array_equal(bg, mini_background())  # not modified


def test_grip_presses_extend_the_signature_over_the_grip_range_and_still_refuse_another_object():
    # a lighter press of the stick: a narrower, shorter contact (ridge width and length grow with the press)
    presses = [height_map_normals(ridge(width=w, length=l)) for w, l in ((2.5, 22.0), (4.0, 30.0), (5.5, 36.0))]
    canonical_only = fit_signature([presses[1]], trained_on="stick")
    with_grips = fit_signature([presses[1]], trained_on="stick", grip_maps=[presses[0], presses[2]])
    between = height_map_normals(ridge(angle_rad=0.7, width=3.2, length=26.0, shift=(1, -2)))  # never captured
    assert UnknownObjectGuard(canonical_only).check(between) is not None
    assert UnknownObjectGuard(with_grips).check(between) is None
    assert UnknownObjectGuard(with_grips).check(height_map_normals(dome())).status == "unknown_object"
    assert with_grips.version == 2 and len(with_grips.grip_means) == 2
    back = ObjectSignature.model_validate_json(with_grips.model_dump_json())
    assert back == with_grips


def test_signatures_of_version_1_still_load_and_malformed_grip_presses_are_refused():
    from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest

    shipped = read_manifest(DEFAULT_BUNDLE)[1].object_signature
    assert shipped is not None and shipped.version in (1, 2)
    v1 = fit_signature([height_map_normals(ridge())]).model_dump()
    v1["version"] = 1
    assert ObjectSignature.model_validate(v1).grip_means == ()
    grip = fit_signature([height_map_normals(ridge())], grip_maps=[height_map_normals(ridge(width=3.0))]).model_dump()
    for bad, match in (({"version": 1}, "version 2"), ({"version": 3}, "reads"),
                       ({"grip_spreads": ()}, "one of each"), ({"grip_means": ((0.0,),)}, "means and")):
        with pytest.raises(ValueError, match=match):
            ObjectSignature.model_validate({**grip, **bad})


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 5), st.integers(1, 6), st.integers(0, 2 ** 31 - 1))
def test_the_grip_path_runs_through_every_press_in_order_and_stays_between_neighbours(presses, steps, seed):
    from equitac_sdk.guards.unknown_object import grip_path

    rng = np.random.default_rng(seed)
    means, spreads = rng.normal(size=(presses, 4)), rng.uniform(0.1, 1.0, size=(presses, 4))
    mu, sigma = grip_path(means, spreads, steps=steps)
    assert mu.shape == sigma.shape == ((presses - 1) * steps + 1, 4)
    np.testing.assert_allclose(mu[::steps], means)  # each press is a vertex, lightest first
    np.testing.assert_allclose(sigma[::steps], spreads)
    lo = np.minimum(means[:-1], means[1:]).repeat(steps, 0) if presses > 1 else means
    hi = np.maximum(means[:-1], means[1:]).repeat(steps, 0) if presses > 1 else means
    inner = mu[:-1] if presses > 1 else mu
    assert np.all(inner >= lo - 1e-12) and np.all(inner <= hi + 1e-12)
