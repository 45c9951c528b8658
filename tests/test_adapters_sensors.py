"""Sensor adapters deliver the real GelSight frames as timestamped RGB, and never a silent old frame.

The frames are the real GelSight ball presses that ship in taxim
(calib/gelsight/dataPack.npz, stored BGR as OpenCV captured them). The only
test double is `RecordedCamera`, a stand-in for camera hardware that cannot
exist here: it has cv2.VideoCapture's methods and serves those real frames,
and can be told to disconnect, stall or freeze like a failing driver.
"""
from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from equitac_sdk.adapters import make_sensor
from equitac_sdk.adapters.opencv import OpenCVSensorConfig, OpenCVTactileSensor, process_bgr_frame
from equitac_sdk.adapters.replay import ReplayTactileSensor, calibration_recording, write_frame_folder
from equitac_sdk.errors import ConfigError, FrameShapeError, SensorError
from equitac_sdk.tactile import TactileFrame

REC = calibration_recording("gelsight")
FRAMES_RGB = REC.frames_rgb[:12]
FRAMES_BGR = np.ascontiguousarray(FRAMES_RGB[..., ::-1])


class RecordedCamera:
    """cv2.VideoCapture stand-in serving real recorded BGR frames (camera hardware cannot exist here).

    disconnect_after: read() returns (False, None) after this many frames (unplugged cable).
    stall_after: read() blocks after this many frames until `unblock` is set (hung driver).
    freeze_after: read() repeats the same frame after this many frames (frozen driver).
    first_delay_s: the first read() takes this long (a driver starting up, a first render).
    """

    def __init__(self, frames_bgr, disconnect_after=None, stall_after=None, freeze_after=None, period_s=0.005,
                 first_delay_s=0.0):
        self.frames = frames_bgr
        self.disconnect_after, self.stall_after, self.freeze_after = disconnect_after, stall_after, freeze_after
        self.period_s = period_s
        self.first_delay_s = first_delay_s
        self.n = 0
        self.unblock = threading.Event()
        self.released = False
        self.props = {}

    def isOpened(self):
        return not self.released

    def set(self, prop, value):
        self.props[prop] = value
        return True

    def get(self, prop):
        return self.props.get(prop, 0.0)

    def read(self):
        time.sleep(self.first_delay_s if self.n == 0 else self.period_s)
        if self.disconnect_after is not None and self.n >= self.disconnect_after:
            return False, None
        if self.stall_after is not None and self.n >= self.stall_after:
            self.unblock.wait(10.0)
            return False, None
        i = self.n if self.freeze_after is None else min(self.n, self.freeze_after)
        self.n += 1
        return True, self.frames[i % len(self.frames)].copy()

    def release(self):
        self.released = True


def index_in(recording, image) -> int:
    """Index of the recorded frame `image` is bit for bit; fails if it is none of them."""
    hits = [k for k, f in enumerate(recording) if np.array_equal(f, image)]
    assert hits, "a frame that is in the recording"
    return hits[0]


def camera_sensor(camera, **fields):
    return OpenCVTactileSensor(OpenCVSensorConfig(device=0, **fields), capture_factory=lambda dev, api: camera)


# -- the recording itself ------------------------------------------------------------------------
def test_recording_is_stored_bgr_and_returned_rgb():
    raw = np.load(REC.path)["f0"]
    np.testing.assert_array_equal(REC.background_rgb, raw[..., ::-1])
    # the real background is bluish: in RGB the third channel is the brightest
    means = REC.background_rgb.reshape(-1, 3).mean(0)
    assert means[2] > means[0] + 5, means


# -- replay ----------------------------------------------------------------------------------------
def test_replay_folder_serves_the_real_frames_bit_for_bit_with_monotonic_stamps(tmp_path):
    write_frame_folder(FRAMES_RGB, tmp_path)
    sensor = ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 100.0, "loop": False})
    frames = []
    with sensor:
        with pytest.raises(SensorError, match="ended after 12 frames"):
            while True:
                frames.append(sensor.read(1.0))
        dropped = sensor.frames_dropped
    # every frame is a recorded one, in order; a slow reader skips frames (counted), never repeats one
    idx = [index_in(FRAMES_RGB, f.image) for f in frames]
    assert all(isinstance(f, TactileFrame) for f in frames)
    assert np.all(np.diff(idx) > 0) and len(frames) + dropped == len(FRAMES_RGB)
    stamps = np.array([f.timestamp_s for f in frames])
    assert np.all(np.diff(stamps) > 0)
    assert abs(stamps[-1] - time.monotonic()) < 5.0  # stamped on the monotonic clock
    # 100 Hz requested: frames idx[0] .. idx[-1] were at least 10 ms apart each
    assert stamps[-1] - stamps[0] >= (idx[-1] - idx[0]) * 0.010 * 0.9


def test_replay_of_taxims_bgr_npz_converts_to_rgb():
    sensor = ReplayTactileSensor({"path": str(REC.path), "array_key": "imgs", "array_color_order": "bgr",
                                  "rate_hz": 100.0})
    with sensor:
        frame = sensor.read(1.0)
    k = index_in(REC.frames_rgb, frame.image)  # one of the presses, converted to RGB
    assert not np.array_equal(frame.image, REC.frames_rgb[k][..., ::-1])


def test_replay_of_a_lossless_video_keeps_colours(tmp_path):
    path = tmp_path / "presses.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 30, (640, 480))
    assert writer.isOpened()
    for f in FRAMES_BGR[:4]:
        writer.write(f)
    writer.release()
    with ReplayTactileSensor({"path": str(path), "rate_hz": 30.0, "loop": True}) as sensor:
        got = [index_in(FRAMES_RGB[:4], sensor.read(1.0).image) for _ in range(6)]
    steps = np.diff(got) % 4
    assert np.all(steps > 0), got  # forward through the video and round again (loop), never a repeat


def test_replay_frame_file_that_vanishes_is_a_sensor_error(tmp_path):
    paths = write_frame_folder(FRAMES_RGB[:3], tmp_path)
    sensor = ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 20.0})
    with sensor:
        sensor.read(1.0)
        paths[1].write_bytes(b"not a png any more")
        paths[2].unlink()
        with pytest.raises(SensorError, match="cannot read replay frame"):
            for _ in range(3):
                sensor.read(1.0)
        with pytest.raises(SensorError):
            sensor.latest()  # the failure sticks: no old frame handed out as new


def test_replay_rejects_what_it_cannot_play(tmp_path):
    with pytest.raises(SensorError, match="no images"):
        ReplayTactileSensor({"path": str(tmp_path)}).start()
    with pytest.raises(SensorError, match="cannot replay"):
        ReplayTactileSensor({"path": str(tmp_path / "x.txt")}).start()
    with pytest.raises(ConfigError, match="rate_hz"):
        ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 0})


def test_background_capture_is_the_median_of_real_background_frames(tmp_path):
    rng = np.random.default_rng(0)
    noisy = [np.clip(REC.background_rgb.astype(int) + rng.integers(-2, 3, REC.background_rgb.shape), 0, 255)
             .astype(np.uint8) for _ in range(5)]
    write_frame_folder(noisy, tmp_path)
    with ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 500.0, "background_frames": 5}) as sensor:
        bg = sensor.capture_background()
    assert bg.dtype == np.uint8 and bg.shape == REC.background_rgb.shape
    np.testing.assert_array_equal(bg, np.median(np.stack(noisy), axis=0).round().astype(np.uint8))
    assert np.abs(bg.astype(int) - REC.background_rgb).max() <= 2


# -- OpenCV / UVC ----------------------------------------------------------------------------------------
def test_opencv_sensor_converts_bgr_to_rgb_and_applies_the_mini_crop():
    cam = RecordedCamera(FRAMES_BGR)
    cfg = OpenCVSensorConfig.gelsight_mini(device=0)
    sensor = OpenCVTactileSensor(cfg, capture_factory=lambda dev, api: cam)
    with sensor:
        frame = sensor.read(1.0)
    assert frame.image.shape == (240, 320, 3) and frame.image.dtype == np.uint8
    bh, bw = int(480 / 7), int(640 / 7)
    want = cv2.resize(FRAMES_RGB[0][bh:480 - bh, bw:640 - bw], (320, 240), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(frame.image, want)
    assert cam.released


def test_opencv_sensor_passes_the_capture_mode_to_the_camera():
    cam = RecordedCamera(FRAMES_BGR)
    with camera_sensor(cam, capture_wh_px=(640, 480), capture_fps_hz=60.0, fourcc="MJPG"):
        pass
    assert cam.props[cv2.CAP_PROP_FRAME_WIDTH] == 640 and cam.props[cv2.CAP_PROP_FRAME_HEIGHT] == 480
    assert cam.props[cv2.CAP_PROP_FPS] == 60.0
    assert cam.props[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"MJPG")


def test_process_bgr_frame_does_not_touch_its_input():
    src = FRAMES_BGR[0].copy()
    out = process_bgr_frame(src, OpenCVSensorConfig(crop_px=(10, 20, 200, 300), output_hw_px=(100, 150)))
    np.testing.assert_array_equal(src, FRAMES_BGR[0])
    assert out.shape == (100, 150, 3) and out.flags.c_contiguous
    with pytest.raises(FrameShapeError, match="crop_px"):
        process_bgr_frame(src, OpenCVSensorConfig(crop_px=(400, 0, 200, 10)))


def test_disconnect_is_a_sensor_error_not_an_old_frame():
    cam = RecordedCamera(FRAMES_BGR, disconnect_after=3)
    with camera_sensor(cam) as sensor:
        got = [sensor.read(1.0) for _ in range(3)]
        with pytest.raises(SensorError, match="disconnected"):
            sensor.read(1.0)
        with pytest.raises(SensorError, match="disconnected"):
            sensor.latest()
    np.testing.assert_array_equal(got[2].image, FRAMES_RGB[2])


def test_stall_raises_on_read_and_latest_keeps_the_old_timestamp():
    cam = RecordedCamera(FRAMES_BGR, stall_after=2)
    sensor = OpenCVTactileSensor(OpenCVSensorConfig(device=0, close_timeout_s=0.2),
                                 capture_factory=lambda dev, api: cam)
    sensor.start()
    try:
        sensor.read(1.0)
        last = sensor.read(1.0)
        with pytest.raises(SensorError, match="stalled: no new frame for 0.200 s"):
            sensor.read(0.2)
        old = sensor.latest()
        assert old is last  # the same frame, with the capture time it had
        assert time.monotonic() - old.timestamp_s >= 0.2
        assert sensor.close() is False  # the driver is stuck inside read(): reported, not hidden
        assert not cam.released         # and the device is not released under the blocked thread
    finally:
        cam.unblock.set()
    with pytest.raises(SensorError, match="closed"):
        sensor.read(0.1)


def test_a_slow_first_frame_is_start_up_not_a_stall():
    # the first frame takes 3 x stall_timeout_s (a driver starting, a first render on a loaded machine)
    cam = RecordedCamera(FRAMES_BGR, first_delay_s=0.6)
    with camera_sensor(cam, stall_timeout_s=0.2, start_timeout_s=10.0) as sensor:
        t0 = time.monotonic()
        first = sensor.read()  # waits up to start_timeout_s for the first frame
        assert time.monotonic() - t0 >= 0.3
        rest = [sensor.read() for _ in range(3)]  # then frames at the camera's rate, within stall_timeout_s
    np.testing.assert_array_equal(first.image, FRAMES_RGB[0])
    assert all(b.timestamp_s > a.timestamp_s for a, b in zip([first, *rest], rest))


def test_an_explicit_timeout_bounds_the_wait_for_the_first_frame_too():
    cam = RecordedCamera(FRAMES_BGR, first_delay_s=0.6)
    with camera_sensor(cam, stall_timeout_s=1.0, start_timeout_s=10.0) as sensor:
        t0 = time.monotonic()
        with pytest.raises(SensorError, match=r"no frame yet: none within read\(timeout_s=0.100\).*start_timeout_s"):
            sensor.read(0.1)
        assert time.monotonic() - t0 < 0.5  # the call's own bound, not start_timeout_s
        np.testing.assert_array_equal(sensor.read().image, FRAMES_RGB[0])  # the sensor itself is fine


def test_a_sensor_that_never_delivers_fails_after_start_timeout_s():
    cam = RecordedCamera(FRAMES_BGR, stall_after=0)
    sensor = camera_sensor(cam, stall_timeout_s=0.05, start_timeout_s=0.3, close_timeout_s=0.2)
    sensor.start()
    try:
        time.sleep(0.1)  # start_timeout_s counts from start(), not from the read() call
        t0 = time.monotonic()
        with pytest.raises(SensorError, match=r"did not start: no first frame .* after start\(\) "
                                              r"\(start_timeout_s = 0.300 s\)"):
            sensor.read()
        assert 0.1 <= time.monotonic() - t0 < 0.3 + 0.2
    finally:
        cam.unblock.set()
        sensor.close()


def test_a_sensor_that_stops_after_frames_stalls_after_stall_timeout_s_not_start_timeout_s():
    cam = RecordedCamera(FRAMES_BGR, stall_after=2)
    sensor = camera_sensor(cam, stall_timeout_s=0.2, start_timeout_s=30.0, close_timeout_s=0.2)
    sensor.start()
    try:
        # the two frames it delivers: a generous wait each, so a loaded machine does not stall them
        last = [sensor.read(timeout_s=5.0) for _ in range(2)][-1]
        t0 = time.monotonic()
        with pytest.raises(SensorError, match=r"stalled: no new frame for 0.200 s \(after 2 frames\)"):
            sensor.read()
        assert 0.2 <= time.monotonic() - t0 < 5.0  # stall_timeout_s, far from the 30 s start-up wait
        assert sensor.latest() is last  # the old frame, with its old timestamp
    finally:
        cam.unblock.set()
        sensor.close()


def test_a_restart_gives_the_sensor_its_start_up_wait_again():
    cam = RecordedCamera(FRAMES_BGR, first_delay_s=0.3)
    sensor = camera_sensor(cam, stall_timeout_s=0.1, start_timeout_s=10.0)
    with sensor:
        sensor.read()
    cam.n, cam.released = 0, False  # the camera starts up slowly again
    with sensor:
        np.testing.assert_array_equal(sensor.read().image, FRAMES_RGB[0])


def test_frozen_driver_repeating_one_image_is_detected():
    cam = RecordedCamera(FRAMES_BGR, freeze_after=1)
    with camera_sensor(cam, max_identical_frames=5) as sensor:
        with pytest.raises(SensorError, match="bit-identical"):
            for _ in range(20):
                sensor.read(1.0)


def test_unusable_camera_frames_become_sensor_errors():
    grey = np.ascontiguousarray(FRAMES_BGR[:, :, :, 0])
    with camera_sensor(RecordedCamera(grey)) as sensor:
        with pytest.raises(SensorError, match="unusable frame"):
            sensor.read(1.0)


def test_a_camera_that_cannot_be_opened_says_so(tmp_path):
    sensor = OpenCVTactileSensor({"device": str(tmp_path / "no_such_video.avi")})
    with pytest.raises(SensorError, match="cannot open tactile camera"):
        sensor.start()
    with pytest.raises(SensorError, match="not started"):
        sensor.read(0.1)


def test_opencv_reads_a_real_video_file_through_cv2(tmp_path):
    path = tmp_path / "mini.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 30, (640, 480))
    for f in FRAMES_BGR[:3]:
        writer.write(f)
    writer.release()
    with make_sensor("opencv", device=str(path)) as sensor:
        frames = [sensor.read(1.0).image for _ in range(3)]
        with pytest.raises(SensorError, match="delivered no frame after 3 frames"):
            sensor.read(1.0)
    for got, want in zip(frames, FRAMES_RGB):
        np.testing.assert_array_equal(got, want)


def test_factory_presets_and_config_errors():
    mini = make_sensor("gelsight_mini", device=2)
    assert mini.config.output_hw_px == (240, 320) and mini.config.crop_border_fraction == pytest.approx(1 / 7)
    digit = make_sensor("digit", device="/dev/video4")
    assert digit.config.capture_wh_px == (320, 240) and digit.config.capture_fps_hz == 60.0
    with pytest.raises(ConfigError, match="unknown sensor"):
        make_sensor("kinect")
    with pytest.raises(ConfigError, match="output_hw_px"):
        make_sensor("opencv", output_hw_px=(0, 320))
    with pytest.raises(ConfigError):
        make_sensor("opencv", stall_timeout_s=-1)
    assert make_sensor("opencv").config.start_timeout_s == 30.0  # generous: a first render on a loaded machine
    for bad in (0, -1.0, float("nan"), float("inf"), "soon"):
        with pytest.raises(ConfigError, match="start_timeout_s"):
            make_sensor("opencv", start_timeout_s=bad)


def test_frames_dropped_counts_frames_the_consumer_never_saw():
    cam = RecordedCamera(FRAMES_BGR, period_s=0.002)
    with camera_sensor(cam, max_identical_frames=0) as sensor:
        sensor.read(1.0)
        time.sleep(0.1)  # the camera delivers while nobody reads
        newest = sensor.read(1.0)
        assert sensor.frames_dropped >= 5
        assert newest is sensor.latest()
