"""The whole path on a real GelSight Mini, without writing Python as a user would.

The authors' frames of a stick (tests/data/gelsight_mini): the imported gs_sdk
calibration reconstructs them, a C8 estimator is really trained (escnn) on two
of them, `equitac bundle` packs it with the stick's signature, and the held-out
third frame is estimated at about 0 deg and applied through correct(). The
same frames through the default bundle (a simulated key) are refused, and
rotated normal maps come out at their rotation angle.
"""
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("escnn")

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest, read_png_rgb  # noqa: E402
from equitac_sdk.chunk import ActionChunk  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402
from equitac_sdk.correction.corrector import CorrectionStatus, TactileCorrector  # noqa: E402
from equitac_sdk.estimation import OnnxYawEstimator  # noqa: E402
from equitac_sdk.geometry.so2 import wrap_to_half_pi  # noqa: E402
from equitac_sdk.geometry.vector_field import rotate_scalar_image, rotate_vector_field  # noqa: E402
from equitac_sdk.guards import BackgroundMismatchWarning, FrameGuards, UnknownObjectGuard  # noqa: E402
from equitac_sdk.reconstruction import OnnxNormalReconstructor  # noqa: E402
from equitac_sdk.tactile import NormalMap, TactileFrame  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "gelsight_mini"
RECONSTRUCTOR = DATA / "reconstructor_gelsight_mini.onnx"
TRAIN, HELD_OUT = ("000000.png", "000003.png"), "000005.png"
# a short real training run (the CLI default is 8 x 15 x 8); enough for two frames of one object
SCHEDULE = ["--epochs", "12", "--steps-per-epoch", "10", "--batch-size", "8"]

pytestmark = pytest.mark.slow


def chunk():
    return ActionChunk.from_matrices(np.eye(4)[None])


@pytest.fixture(scope="module")
def stick_bundle(tmp_path_factory):
    """capture-like folder -> train-estimator -> bundle, all through the CLI."""
    root = tmp_path_factory.mktemp("mini")
    canon = root / "canonical"
    canon.mkdir()
    for name in TRAIN:
        shutil.copy(DATA / name, canon / name)
    shutil.copy(DATA / "background.png", canon / "background.png")
    est = root / "stick.onnx"
    assert main(["train-estimator", "--frames", str(canon), "--reconstructor", str(RECONSTRUCTOR), "--out", str(est),
                 "--object", "stick", *SCHEDULE]) == 0
    out = root / "bundle"
    assert main(["bundle", "--reconstructor", str(RECONSTRUCTOR), "--estimator", str(est), "--background",
                 str(canon / "background.png"), "--canonical", str(canon), "--out", str(out),
                 "--sensor-preset", "gelsight_mini_processed"]) == 0
    return out


def test_the_held_out_real_frame_is_estimated_at_about_zero_and_applied(stick_bundle):
    manifest = read_manifest(stick_bundle)[1]
    assert manifest.object_signature is not None and manifest.object_signature.trained_on == "stick"
    assert manifest.sensor.name == "GelSight Mini"
    corrector = load_bundle(stick_bundle)
    r = corrector.correct(chunk(), TactileFrame(read_png_rgb(DATA / HELD_OUT), corrector._clock()))
    assert r.status is CorrectionStatus.APPLIED, r.message
    assert abs(math.degrees(r.alpha_t_rad)) < 5.0


def test_rotated_real_normal_maps_come_out_at_the_rotation_angle(stick_bundle):
    est = OnnxYawEstimator(stick_bundle / "estimator.onnx")
    rec = OnnxNormalReconstructor(RECONSTRUCTOR)
    guard = UnknownObjectGuard(read_manifest(stick_bundle)[1].object_signature)
    for name in (*TRAIN, HELD_OUT):
        nm = rec.reconstruct(read_png_rgb(DATA / name))
        for deg in (-70.0, -30.0, 45.0, 80.0):
            a = math.radians(deg)
            turned = NormalMap(rotate_vector_field(nm.normals, a),
                               rotate_scalar_image(nm.contact_mask.astype(np.float32), a) > 0.5, nm.mm_per_px)
            e = est.estimate(turned)
            # an in-hand yaw theta (CCW) is corrected by alpha_t = -theta
            assert abs(math.degrees(wrap_to_half_pi(e.alpha_t_rad + a))) < 6.0, (name, deg)
            assert guard.check(turned) is None, (name, deg)  # the stick, turned, is still the stick


def test_the_default_bundle_refuses_the_real_stick(stick_bundle):
    frames = [read_png_rgb(DATA / n) for n in (*TRAIN, HELD_OUT)]
    # as shipped: its (simulated) background is not this sensor's -> whole-pad contact, refused
    default = load_bundle()
    for f in frames:
        r = default.correct(chunk(), TactileFrame(f, default._clock()))
        assert r.status is CorrectionStatus.BACKGROUND_MISMATCH and not r.applied, r.message
    # with this sensor's background set, the calibration still is another sensor's: warned, then refused
    with pytest.warns(BackgroundMismatchWarning):
        default.reconstructor.set_background(read_png_rgb(DATA / "background.png"))
    for f in frames:
        r = default.correct(chunk(), TactileFrame(f, default._clock()))
        assert r.status is CorrectionStatus.BACKGROUND_MISMATCH, r.message
    # the default bundle's estimator on correctly reconstructed stick frames: it was trained on a key -> unknown
    sig = read_manifest(DEFAULT_BUNDLE)[1].object_signature
    corrector = TactileCorrector(OnnxNormalReconstructor(RECONSTRUCTOR), default.estimator,
                                 guard=FrameGuards([UnknownObjectGuard(sig)]))
    for f in frames:
        r = corrector.correct(chunk(), TactileFrame(f, corrector._clock()))
        assert r.status is CorrectionStatus.UNKNOWN_OBJECT and "key" in r.message, r.message
        assert r.alpha_rad == 0.0 and r.residual_rad == 0.0


def test_a_new_user_gets_a_live_view_video_from_the_replay_sensor(stick_bundle, tmp_path, capsys):
    replay = tmp_path / "recording"
    replay.mkdir()
    for k, name in enumerate((HELD_OUT, *TRAIN)):
        shutil.copy(DATA / name, replay / f"f{k}.png")
    video = tmp_path / "live.avi"
    rc = main(["live", "--sensor", f"replay:{replay}", "--bundle", str(stick_bundle), "--headless", "--out",
               str(video), "--max-frames", "6", "--rate-hz", "30"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "6 frames: applied 6" in text
    cap = cv2.VideoCapture(str(video))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 6
