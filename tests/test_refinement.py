"""Registration refinement of a yaw estimate (estimation.refinement): runtime only, numpy + OpenCV."""
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.errors import ConfigError, FrameShapeError
from equitac_sdk.estimation.refinement import (RefinedYawEstimator, RefinementConfig, RegistrationRefiner,
                                               remove_mean_tilt)
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns
from equitac_sdk.tactile import NormalMap

from estimator_synthetic import bump_normals


def _bump(angle_rad=0.0, px=64):
    """The bump object, small enough to stay inside the grid's inscribed disc at every yaw (as a contact does)."""
    return bump_normals(px, px, angle_rad, scale=0.6)


def _map(normals):
    return NormalMap(normals=normals, contact_mask=np.ones(normals.shape[:2], bool), mm_per_px=0.06)


def _estimate(alpha_t_rad):
    return YawEstimate(double_angle=np.array([np.cos(-2 * alpha_t_rad), np.sin(-2 * alpha_t_rad)]),
                       alpha_t_rad=float(alpha_t_rad), confidence=0.9)


@pytest.fixture(scope="module")
def refiner():
    return RegistrationRefiner(_bump()[None], RefinementConfig(input_px=64, window_deg=3.0, step_deg=0.5))


@pytest.mark.parametrize("angle_deg", [-70.0, -12.3, 7.7, 33.0, 81.0])
def test_refinement_moves_a_perturbed_estimate_to_the_true_yaw(refiner, angle_deg):
    # the object turned CCW by g needs alpha_t = -g; the network is 1.5 deg off
    g = np.radians(angle_deg)
    frame = _map(_bump(g))
    truth = float(wrap_to_half_pi(-g))
    for off_deg in (-1.5, 1.5):
        out = refiner.refine(frame, _estimate(truth + np.radians(off_deg)))
        assert abs(np.degrees(wrap_to_half_pi(out.alpha_t_rad - truth))) < 0.25
        assert out.confidence == 0.9


def test_the_other_half_turn_is_searched_too(refiner):
    # alpha_t and alpha_t + pi are one answer of the double-angle output; the half the object really
    # is in wins, and the refined answer is the same modulo pi
    g = np.radians(140.0)
    out = refiner.refine(_map(_bump(g)), _estimate(float(wrap_to_half_pi(-g + np.radians(1.0)))))
    assert abs(np.degrees(wrap_to_half_pi(out.alpha_t_rad + g))) < 0.25


def test_an_optimum_on_the_window_edge_keeps_the_network_estimate(refiner):
    est = _estimate(np.radians(-30.0 + 10.0))  # 10 deg off, outside the 3 deg window
    out = refiner.refine(_map(_bump(np.radians(30.0))), est)
    assert out is est


@given(bx=st.floats(-0.04, 0.04), by=st.floats(-0.04, 0.04), k=st.integers(0, 3))
@settings(max_examples=40, deadline=None)
def test_mean_tilt_removal_cancels_a_sensor_fixed_offset_and_commutes_with_turns(bx, by, k):
    # a reconstructor that adds a constant in-plane vector b inside the contact (sensor-fixed: it does
    # not turn with the object; ~(0, 0.035) measured on the shipped one) gives the same field after
    # removal; removal commutes with quarter turns. Contact: tilt > 0.06, flat gel elsewhere.
    n = bump_normals(48, 48, 0.4)
    contact = np.linalg.norm(n[..., :2], axis=-1) > 0.06
    n[~contact] = (0.0, 0.0, 1.0)
    biased = n.copy()
    biased[..., 0] += bx * contact
    biased[..., 1] += by * contact
    biased[..., 2] = np.sqrt(np.clip(1 - biased[..., 0] ** 2 - biased[..., 1] ** 2, 0, 1))
    np.testing.assert_allclose(remove_mean_tilt(biased)[contact], remove_mean_tilt(n)[contact], atol=2e-5)
    np.testing.assert_allclose(remove_mean_tilt(rotate_field_quarter_turns(n, k)),
                               rotate_field_quarter_turns(remove_mean_tilt(n), k), atol=1e-6)
    out = remove_mean_tilt(n)
    assert np.abs(out[..., :2][contact].mean(axis=0)).max() < 1e-5
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-5)


def test_config_and_inputs_are_checked():
    with pytest.raises(ConfigError, match="step_deg"):
        RefinementConfig(window_deg=1.0, step_deg=2.0)
    with pytest.raises(ConfigError):
        RefinementConfig(window_deg=-1.0)
    assert np.degrees(RefinementConfig(window_deg=3.0, step_deg=1.0).offsets_rad).round(6).tolist() == \
        [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]
    with pytest.raises(FrameShapeError):
        RegistrationRefiner(np.zeros((48, 48, 3), np.float32))


def test_refined_estimator_wraps_any_estimator(refiner):
    class Fixed:
        input_px = 96

        def estimate(self, normal_map):
            return _estimate(np.radians(-20.0 + 1.0))

    wrapped = RefinedYawEstimator(Fixed(), refiner)
    out = wrapped.estimate(_map(_bump(np.radians(20.0))))
    assert abs(np.degrees(out.alpha_t_rad) + 20.0) < 0.25
    assert wrapped.input_px == 96


def test_refinement_imports_no_training_stack():
    code = ("import sys, equitac_sdk.estimation.refinement; "
            "bad = [m for m in ('torch', 'escnn', 'equitac_sdk.training') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_bundle_can_carry_the_refinement_and_is_checked_like_its_models(tmp_path):
    # opt-in: the shipped bundle has none; a bundle written with references runs estimate -> refine,
    # and its references file is hashed and verified like the models
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest, write_bundle
    from equitac_sdk.errors import ModelFileError

    plain = load_bundle()
    assert not isinstance(plain.estimator, RefinedYawEstimator)
    frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]
    refs = np.stack([plain.reconstructor.reconstruct(f).normals for f in frames[:2]])
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    from equitac_sdk.bundle import read_png_rgb

    background = read_png_rgb(DEFAULT_BUNDLE / manifest.background_file) if manifest.background_file else None
    folder = write_bundle(tmp_path / "b", manifest.model_copy(update={"files": {}}),
                          DEFAULT_BUNDLE / manifest.reconstructor_file, DEFAULT_BUNDLE / manifest.estimator_file,
                          background=background, refinement_references=refs,
                          estimator_int8_path=DEFAULT_BUNDLE / manifest.estimator_int8_file)
    _, written = read_manifest(folder)
    assert written.refinement == RefinementConfig() and written.refinement_file in written.files
    refined = load_bundle(folder)
    assert isinstance(refined.estimator, RefinedYawEstimator)
    normal_map = refined.reconstructor.reconstruct(frames[3])
    net = refined.estimator.estimator.estimate(normal_map)
    out = refined.estimator.estimate(normal_map)
    assert abs(np.degrees(wrap_to_half_pi(out.alpha_t_rad - net.alpha_t_rad))) <= RefinementConfig().window_deg
    (folder / written.refinement_file).write_bytes(b"not an npz")
    with pytest.raises(ModelFileError):
        load_bundle(folder)


@pytest.mark.parametrize("damage", ["truncated", "flipped"])
def test_a_damaged_references_file_with_a_matching_hash_is_a_model_file_error_naming_it(tmp_path, damage):
    """A truncated .npz whose hash was edited to match raised zipfile.BadZipFile; now ModelFileError."""
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest, read_png_rgb, rehash_bundle, write_bundle
    from equitac_sdk.errors import ModelFileError

    plain = load_bundle()
    frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]
    refs = np.stack([plain.reconstructor.reconstruct(f).normals for f in frames[:2]])
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    folder = write_bundle(tmp_path / "b", manifest.model_copy(update={"files": {}}),
                          DEFAULT_BUNDLE / manifest.reconstructor_file, DEFAULT_BUNDLE / manifest.estimator_file,
                          background=read_png_rgb(DEFAULT_BUNDLE / "background.png"), refinement_references=refs,
                          estimator_int8_path=DEFAULT_BUNDLE / manifest.estimator_int8_file)
    path = folder / read_manifest(folder)[1].refinement_file
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    else:
        path.write_bytes(data[:40] + bytes([data[40] ^ 0xFF]) + data[41:])
    rehash_bundle(folder, read_manifest(folder)[1])  # the hash matches the damaged file
    with pytest.raises(ModelFileError, match=r"refinement.npz: cannot read refinement references"):
        load_bundle(folder)
