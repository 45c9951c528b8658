"""`equitac capture`, `bundle`, `live` and `doctor` with the replay sensor (or a recording) as a GelSight Mini."""
import re
import shutil
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest

from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.cli import main
from equitac_sdk.cli.sensor_spec import parse_sensor_spec
from equitac_sdk.errors import ConfigError

DATA = Path(__file__).resolve().parent / "data" / "gelsight_mini"
FRAMES = ("000000.png", "000003.png", "000005.png")


@pytest.fixture
def recordings(tmp_path):
    bg, press = tmp_path / "no_contact", tmp_path / "press"
    bg.mkdir()
    press.mkdir()
    shutil.copy(DATA / "background.png", bg / "bg.png")
    for name in FRAMES:
        shutil.copy(DATA / name, press / name)
    return bg, press


def same_image(a, b):
    return np.array_equal(cv2.imread(str(a)), cv2.imread(str(b)))


#: "  [live] frame K: STATUS, alpha_t +A.A deg, alpha +B.B deg, ..." (alpha_t "-" when not estimated)
FRAME_LINE = re.compile(r"\[live\] frame (\d+): (\w+), alpha_t ([+-]\d+\.\d|-)(?: deg)?, alpha ([+-]\d+\.\d) deg, ")


def test_sensor_specs():
    assert parse_sensor_spec("gelsight_mini:0") == ("gelsight_mini", {"device": 0})
    assert parse_sensor_spec("digit:/dev/video2") == ("digit", {"device": "/dev/video2"})
    assert parse_sensor_spec("replay:frames/") == ("replay", {"path": "frames/"})
    with pytest.raises(ConfigError, match="needs a path"):
        parse_sensor_spec("replay")
    with pytest.raises(ConfigError, match="expected one of"):
        parse_sensor_spec("kinect:0")


def test_capture_a_background_and_timed_frames_from_the_replay_sensor(recordings, tmp_path, capsys):
    bg, press = recordings
    canon = tmp_path / "canon"
    assert main(["capture", "--sensor", f"replay:{bg}", "--background", "--out", str(canon / "background.png"),
                 "--average", "5", "--rate-hz", "20"]) == 0
    assert same_image(canon / "background.png", DATA / "background.png")  # median of identical frames
    text = capsys.readouterr().out  # the messages say what --average does: a per-pixel median, not a mean
    assert "5 frames (--average), combined as their per-pixel median (not the mean)" in text, text
    assert "(240x320 px, per-pixel median of 5 frames)" in text, text
    assert main(["capture", "--sensor", f"replay:{press}", "--frames", str(canon), "--count", "3", "--interval-s", "0",
                 "--warmup", "0", "--rate-hz", "4"]) == 0
    text = capsys.readouterr().out
    assert "[3/3] wrote" in text
    for k, name in enumerate(FRAMES):  # each served frame read once, in order
        assert same_image(canon / f"frame_{k:03d}.png", DATA / name)


def test_capture_waits_for_enter_and_says_so(recordings, tmp_path, capsys, monkeypatch):
    import io

    _, press = recordings
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))
    rc = main(["capture", "--sensor", f"replay:{press}", "--frames", str(tmp_path / "c"), "--count", "2",
               "--rate-hz", "20"])
    captured = capsys.readouterr()
    assert rc == 1 and "press the object on the gel, then Enter" in captured.out
    assert "stdin closed" in captured.err and (tmp_path / "c" / "frame_000.png").is_file()


def key_canonical_frames(folder, n=2):
    """The default bundle's training object at its canonical yaw (sim.dataset.canonical_set, rendered as the shipped
    estimator's training frames were, pressed 0.8 mm) as canonical PNGs, with the renderer's background.

    `equitac bundle` writes only a bundle whose estimator is the signature's object and whose own corrector
    applies every canonical frame, so a fast test bundles the shipped key estimator with key frames (a real
    stick estimator is trained in test_gelsight_mini_real.py).
    """
    pytest.importorskip("taxim")
    from equitac_sdk.sim.dataset import canonical_set

    canonical = canonical_set("key", n_frames=n, progress=False)
    folder.mkdir()
    for k, rgb in enumerate(canonical.frames):
        cv2.imwrite(str(folder / f"key_{k:03d}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    cv2.imwrite(str(folder / "background.png"), np.ascontiguousarray(canonical.background[..., ::-1]))
    return folder


def key_bundle_args(canon, *extra):
    """`equitac bundle` argv of the shipped key reconstructor and estimator on the canonical folder canon."""
    return ["bundle", "--reconstructor", str(DEFAULT_BUNDLE / "reconstructor.onnx"), "--estimator",
            str(DEFAULT_BUNDLE / "estimator.onnx"), "--background", str(canon / "background.png"),
            "--canonical", str(canon), *extra]


def test_bundle_refuses_canonical_frames_that_are_not_at_the_canonical_yaw(tmp_path, capsys):
    """The shipped demo frames are the key at 12 yaws: as canonical frames the layout guard (which turns each frame
    back by its yaw estimate onto the canonical maps) does not apply them, so nothing is written."""
    canon = tmp_path / "canon"
    canon.mkdir()
    for k, rgb in enumerate(np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][:3]):  # at +80, 0 and -39 deg
        cv2.imwrite(str(canon / f"key_{k:03d}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    shutil.copy(DEFAULT_BUNDLE / "background.png", canon / "background.png")
    rc = main(key_bundle_args(canon, "--out", str(tmp_path / "b")))
    err = capsys.readouterr().err
    assert rc == 1 and "not applied by this bundle's own corrector" in err and "layout" in err, err
    assert not (tmp_path / "b").exists()


def test_bundle_and_live_without_python(recordings, tmp_path, capsys):
    _, press = recordings
    canon = key_canonical_frames(tmp_path / "canon")
    out = tmp_path / "bundle"
    rc = main(key_bundle_args(canon, "--out", str(out), "--name", "my_key"))
    text = capsys.readouterr().out
    assert rc == 0, text
    m = read_manifest(out)[1]
    assert m.name == "my_key" and m.object_signature.trained_on == "key" and m.object_signature.canonical_maps == 2
    assert m.training["canonical_frames"] == ["key_000.png", "key_001.png"] and m.frame_hw_px == (240, 320)
    assert text.count("key_000.png: applied") + text.count("key_001.png: applied") == 2, text
    frames_out = tmp_path / "live_png"
    rc = main(["live", "--sensor", f"replay:{press}", "--bundle", str(out), "--headless", "--out", str(frames_out),
               "--max-frames", "3", "--rate-hz", "4"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "background matches" in text and "live: 3 frames:" in text
    panels = sorted(frames_out.glob("live_*.png"))
    assert len(panels) == 3 and cv2.imread(str(panels[0])).shape == (240, 3 * 320, 3)
    # one line per frame: its status (the summary's), alpha_t ("-": refused, no estimate) and alpha in deg
    lines = FRAME_LINE.findall(text)
    assert [int(k) for k, *_ in lines] == [0, 1, 2], text
    summary = re.search(r"live: 3 frames: (.*);", text).group(1)
    assert summary == ", ".join(f"{k} {v}" for k, v in sorted(Counter(st for _, st, _, _ in lines).items())), text


def test_bundle_without_canonical_frames_warns_that_it_has_no_unknown_object_guard(tmp_path, capsys):
    rc = main(["bundle", "--reconstructor", str(DATA / "reconstructor_gelsight_mini.onnx"), "--estimator",
               str(DEFAULT_BUNDLE / "estimator.onnx"), "--background", str(DATA / "background.png"),
               "--out", str(tmp_path / "b")])
    assert rc == 0
    err = capsys.readouterr().err.strip().splitlines()  # one line, not a raw UserWarning with a source path
    assert len(err) == 1 and err[0].startswith("warning: no --canonical frames") and "no unknown-object guard" in err[0]
    assert read_manifest(tmp_path / "b")[1].object_signature is None


def test_bundle_with_refine_stores_the_canonical_maps_and_loads_a_refining_corrector(tmp_path, capsys):
    from equitac_sdk.bundle import load_bundle
    from equitac_sdk.estimation.refinement import RefinedYawEstimator, load_references

    canon = key_canonical_frames(tmp_path / "canon")
    args = key_bundle_args(canon, "--out", str(tmp_path / "b"), "--refine")
    assert main(args) == 0
    assert "registration refinement on" in capsys.readouterr().out
    m = read_manifest(tmp_path / "b")[1]
    refs = load_references(tmp_path / "b" / m.refinement_file)
    assert m.refinement is not None and refs.shape[0] == 2 and refs.shape[-1] == 3
    assert isinstance(load_bundle(tmp_path / "b").estimator, RefinedYawEstimator)
    assert main(args[:args.index("--canonical")] + ["--out", str(tmp_path / "c"), "--refine"]) == 1
    assert "expected --canonical DIR too" in capsys.readouterr().err


def test_live_prints_status_alpha_t_and_alpha_of_every_frame(tmp_path, capsys):
    # the default bundle's own stored frames (simulated key presses at known yaws), replayed: applied frames
    from equitac_sdk.adapters.replay import write_frame_folder
    from equitac_sdk.bundle import load_bundle
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.tactile import TactileFrame

    frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][:3]  # (3, 240, 320, 3) uint8 RGB
    write_frame_folder(frames, tmp_path / "demo")
    rc = main(["live", "--sensor", f"replay:{tmp_path / 'demo'}", "--headless", "--out", str(tmp_path / "panels"),
               "--max-frames", "3", "--rate-hz", "4"])
    text = capsys.readouterr().out
    assert rc == 0, text
    lines = FRAME_LINE.findall(text)
    assert len(lines) == 3 and all(status == "applied" for _, status, _, _ in lines), text
    # each printed alpha_t (deg, 0.1) is the one correct() gives that frame through the same bundle, so a doc's
    # "frame at -2.6 deg" can be checked against this output
    corrector, identity = load_bundle(None), ActionChunk.from_matrices(np.eye(4)[None])
    served = set()
    for image in frames:
        result = corrector.correct(identity, TactileFrame(image, corrector._clock()))
        assert result.alpha_t_rad is not None, result.message
        served.add(f"{np.degrees(result.alpha_t_rad):+.1f}")
    assert {alpha_t for _, _, alpha_t, _ in lines} <= served, (text, served)
    # alpha, the correction held, moves from 0 towards alpha_t by bounded steps (the same sign as the estimate)
    alpha_t0, alpha0 = float(lines[0][2]), float(lines[0][3])
    assert alpha0 * alpha_t0 >= 0.0 and abs(alpha0) <= abs(alpha_t0) + 0.05, text


def test_live_with_the_default_bundle_on_a_mini_reports_the_background_mismatch(recordings, tmp_path, capsys):
    _, press = recordings
    rc = main(["live", "--sensor", f"replay:{press}", "--headless", "--out", str(tmp_path / "v.avi"),
               "--max-frames", "3", "--rate-hz", "4", "--print-every", "2"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "3 frames: background_mismatch 3" in text
    # --print-every 2: frames 0 and 2; a refused frame has no estimate and holds no correction
    assert FRAME_LINE.findall(text) == [("0", "background_mismatch", "-", "+0.0"),
                                        ("2", "background_mismatch", "-", "+0.0")], text


def test_live_refuses_headless_without_an_output(recordings, tmp_path, capsys):
    _, press = recordings
    assert main(["live", "--sensor", f"replay:{press}", "--headless"]) == 1
    assert "--headless needs --out" in capsys.readouterr().err
    out = str(tmp_path / "x.avi")
    assert main(["live", "--sensor", f"replay:{press}", "--headless", "--out", out, "--print-every", "-1"]) == 1
    assert "--print-every -1: expected >= 0" in capsys.readouterr().err


def test_doctor_prints_frame_sizes_h_x_w_like_every_other_command(recordings, tmp_path, capsys):
    # the camera check on a recording (a video file OpenCV reads like a camera), read as a GelSight Mini
    _, press = recordings
    video = tmp_path / "mini.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"FFV1"), 30, (320, 240))  # (W, H) for OpenCV
    for name in FRAMES:
        writer.write(cv2.imread(str(press / name)))
    writer.release()
    rc = main(["doctor", "--camera", str(video)])
    text = capsys.readouterr().out
    hw = tuple(read_manifest(DEFAULT_BUNDLE)[1].frame_hw_px)
    assert hw == (240, 320)  # H x W, as frame_hw_px and every other command print it
    assert f"one stored frame {hw[0]}x{hw[1]} px (H x W) through correct()" in text, text
    assert f"camera {str(video)!r}: one frame 240x320 px (H x W) read" in text, text
    assert rc == 0, text


def test_bundle_with_grip_presses_accepts_a_lighter_grasp_that_the_canonical_press_alone_refuses(tmp_path, capsys):
    from equitac_sdk.bundle import load_bundle
    from equitac_sdk.sim.dataset import grip_press_set, render_object_set

    canon = key_canonical_frames(tmp_path / "canon")  # the shipped key frames, pressed 0.8 mm
    grips = tmp_path / "grips"
    grips.mkdir()
    for k, rgb in enumerate(grip_press_set("key", [0.5, 0.6, 0.7, 0.8], progress=False).frames):  # lightest first
        cv2.imwrite(str(grips / f"grip_{k}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    args = key_bundle_args(canon)
    assert main(args + ["--out", str(tmp_path / "plain")]) == 0
    assert main(args + ["--grip-presses", str(grips), "--out", str(tmp_path / "grip")]) == 0
    assert "and 4 grip presses" in capsys.readouterr().out
    sig = read_manifest(tmp_path / "grip")[1].object_signature
    assert sig is not None and len(sig.grip_means) == 4 and sig.version == 2
    # a lighter grasp at another yaw and place, never captured: 0.6 mm, 35 deg, 0.4 mm off centre
    light = render_object_set("key", np.radians([35.0]), np.array([[0.3, -0.25]]), press_depth_mm=0.6, seed=5,
                              progress=False).frames[0]
    plain, grip = load_bundle(tmp_path / "plain"), load_bundle(tmp_path / "grip")
    assert plain.guard.check(plain.reconstructor.reconstruct(light)).status == "unknown_object"
    assert grip.guard.check(grip.reconstructor.reconstruct(light)) is None
    m = read_manifest(tmp_path / "grip")[1]  # the grip presses' maps stored for the layout guard, and it applies
    assert m.grip_press_file == "grip_presses.npz" and m.layout_guard is not None
    assert sum(type(g).__name__ == "LayoutGuard" for g in grip.guard.guards) == 1
    assert grip.correct(ActionChunk.from_matrices(np.eye(4)[None]), light, commit=False).status.applied
    # another object is still refused with grip presses
    coin = render_object_set("coin", np.zeros(1), np.zeros((1, 2)), seed=5, progress=False).frames[0]
    assert grip.guard.check(grip.reconstructor.reconstruct(coin)).status == "unknown_object"
    assert main(args[:args.index("--canonical")] + ["--grip-presses", str(grips), "--out", str(tmp_path / "c")]) == 1
    assert "expected --canonical DIR too" in capsys.readouterr().err


def test_a_bundle_without_a_signature_lets_the_layout_guard_alone_tell_objects_apart(tmp_path, capsys):
    """--no-signature: no grip presses, yet a lighter grasp at another yaw and place is applied (the signature of
    the canonical press refuses it), and a coin is refused by the layout guard; the reference count is checked."""
    from equitac_sdk.bundle import load_bundle, rehash_bundle
    from equitac_sdk.errors import ModelMetadataError
    from equitac_sdk.estimation.refinement import load_references, save_references
    from equitac_sdk.sim.dataset import render_object_set

    canon = key_canonical_frames(tmp_path / "canon")
    assert main(key_bundle_args(canon, "--out", str(tmp_path / "b"), "--no-signature")) == 0
    assert "no object signature (--no-signature)" in capsys.readouterr().out
    m = read_manifest(tmp_path / "b")[1]
    assert m.object_signature is None and m.layout_guard is not None
    c = load_bundle(tmp_path / "b")
    chunk = ActionChunk.from_matrices(np.eye(4)[None])
    light = render_object_set("key", np.radians([35.0]), np.array([[0.3, -0.25]]), press_depth_mm=0.6, seed=5,
                              progress=False).frames[0]
    assert c.correct(chunk, light, commit=False).status.applied
    coin = render_object_set("coin", np.zeros(1), np.zeros((1, 2)), seed=5, progress=False).frames[0]
    trusting = load_bundle(tmp_path / "b", min_confidence=0.0)  # past the confidence check, to the layout guard
    r = trusting.correct(chunk, coin, commit=False)
    assert r.status.value == "unknown_object" and "layout" in r.message, r.message
    assert main(key_bundle_args(canon, "--out", str(tmp_path / "c"), "--no-signature", "--no-layout-guard")) == 1
    assert "--no-signature leaves the layout guard" in capsys.readouterr().err
    refs = load_references(tmp_path / "b" / m.refinement_file)  # one map dropped, files rehashed: refused
    save_references(tmp_path / "b" / m.refinement_file, refs[:1])
    rehash_bundle(tmp_path / "b")
    with pytest.raises(ModelMetadataError, match="holds 1 normal maps but the manifest lists 2"):
        load_bundle(tmp_path / "b")


def test_a_bundle_with_canonical_frames_stores_their_maps_for_the_slip_stage(tmp_path):
    """`equitac bundle --canonical` stores the canonical normal maps (the refinement off without --refine), and
    SlipCorrector.from_bundle builds its slip stage on them: no shifter to assemble by hand."""
    pytest.importorskip("taxim")
    from equitac_sdk import ActionChunk, TactileFrame
    from equitac_sdk.correction.slip import SlipCorrector, SlipStatus
    from equitac_sdk.errors import ConfigError
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, render_object_set

    canonical = canonical_set("key", progress=False)
    canon = tmp_path / "canon"
    canon.mkdir()
    for k, rgb in enumerate(canonical.frames):
        cv2.imwrite(str(canon / f"key_{k:03d}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    cv2.imwrite(str(canon / "background.png"), np.ascontiguousarray(canonical.background[..., ::-1]))
    # the simulated sensor's contact threshold (its noise)
    assert main(key_bundle_args(canon, "--out", str(tmp_path / "b"),
                                "--contact-threshold", str(SIM_CONTACT_THRESHOLD_RGB_LEVELS))) == 0
    m = read_manifest(tmp_path / "b")[1]
    assert m.refinement is None and m.refinement_file == "canonical_normals.npz" and m.refinement_file in m.files
    t = [0.0]
    slip = SlipCorrector.from_bundle(tmp_path / "b", clock=lambda: t[0], slip_config={"enabled": True})
    # its slip stage measures what one built by hand on the same frames does (the stored maps are their squares)
    from equitac_sdk.estimation.pad_shift import PadShiftEstimator

    rec = slip.reconstructor
    by_hand = PadShiftEstimator(np.stack([rec.reconstruct(f).normals for f in canonical.frames]),
                                rec.reconstruct(canonical.frames[0]).mm_per_px)
    nm = rec.reconstruct(render_object_set("key", [0.4], [[1.5, 0.7]], allow_partial=True, progress=False).frames[0])
    np.testing.assert_allclose(slip.shifter.estimate(nm, -0.4).shift_sensor_mm, [1.5, 0.7], atol=0.05)
    np.testing.assert_allclose(slip.shifter.estimate(nm, -0.4).shift_sensor_mm, by_hand.estimate(nm, -0.4).shift_sensor_mm,
                               atol=0.01)
    # and the corrector applies it
    image = render_object_set("key", [0.4], [[1.5, 0.7]], allow_partial=True, progress=False).frames[0]
    for _ in range(30):
        t[0] += 1 / 30
        r = slip.correct(ActionChunk.from_matrices(np.eye(4)[None]), TactileFrame(image, t[0]))
    assert r.slip_status == SlipStatus.APPLIED, (r.status, r.message)
    np.testing.assert_allclose(r.shift_m, [0.0015, 0.0007], atol=5e-5)
    with pytest.raises(ConfigError, match="stores no canonical normal maps"):
        SlipCorrector.from_bundle()  # the shipped bundle predates them
