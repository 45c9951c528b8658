"""TactileSensor: the delivery contract every sensor adapter keeps.

A capture thread grabs frames as fast as the device delivers them and stamps
each with time.monotonic() right after it arrives (the clock the corrector
uses to reject stale frames). Consumers either wait for the next new frame
(`read`) or take the newest one without waiting (`latest`).

Two waits, two settings:
* start-up (`start_timeout_s`, counted from start()): the wait for the first
  frame, which may be long (a camera's driver and exposure settling, a
  simulated sensor's first render on a loaded machine);
* stall (`stall_timeout_s`, once the first frame has arrived): the longest a
  `read` waits for the next one.

Failure is never silent:
* disconnect (the device stops delivering, a file vanishes): the capture
  thread stops and every later `read` / `latest` raises SensorError saying why;
* no first frame within `start_timeout_s` of start(): `read` raises SensorError;
* stall (after the first frame, no new frame within `stall_timeout_s`): `read`
  raises SensorError; `latest` keeps returning the old frame *with its old
  timestamp*, which the corrector reports as `stale_frame`;
* a frozen driver that repeats one image: a real tactile camera has sensor
  noise, so `max_identical_frames` bit-identical frames in a row raise
  SensorError (0 disables the check, e.g. for noise-free synthetic input).

Subclasses implement `_open`, `_grab` (block until the next frame; return an
(H, W, 3) uint8 RGB image, or raise SensorError) and `_close`.
"""
from __future__ import annotations

import abc
import threading
import time
from typing import cast

import numpy as np
from pydantic import ConfigDict, Field
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError, EquitacError, SensorError
from equitac_sdk.tactile import TactileFrame, check_rgb_image


class SensorConfig(EquitacConfig):
    """Settings every sensor adapter shares (s, counts)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    start_timeout_s: float = Field(
        default=30.0, gt=0.0, allow_inf_nan=False,
        description="How long read() waits for the first frame, counted from start() opening the device (s): "
                    "covers what a sensor does before it delivers (a camera's driver start-up and exposure "
                    "settling, a simulated sensor's first frame on a loaded machine); no first frame by then "
                    "is a SensorError. 30 s is generous for a first Taxim frame at a load of 6 on 2 cores.")
    stall_timeout_s: float = Field(
        default=1.0, gt=0.0, allow_inf_nan=False,
        description="Once the first frame has arrived: read() raises SensorError if no new frame arrives for "
                    "this long (s). The wait for the first frame is start_timeout_s.")
    max_identical_frames: int = Field(default=30, ge=0, description="Bit-identical frames in a row that count as a frozen "
                                                             "driver (SensorError); 0 disables the check.")
    background_frames: int = Field(default=10, ge=1, description="Frames whose per-pixel median "
                                                            "capture_background() returns.")
    close_timeout_s: float = Field(default=2.0, gt=0.0, description="How long close() waits for the capture thread.")



class TactileSensor(abc.ABC):
    """Base class of the sensor adapters: threaded capture, timestamps, failure detection.

    Use as a context manager (`with sensor:`) or call start() / close().
    Frames are TactileFrame: image (H, W, 3) uint8 RGB, timestamp_s = monotonic
    capture time (s). Thread-safe: read/latest may be called from any thread.
    """

    def __init__(self, config: SensorConfig, clock=time.monotonic):
        self.config = config
        self._clock = clock
        self._cond = threading.Condition()
        self._latest: TactileFrame | None = None
        self._seq = 0            # frames captured so far
        self._started_s = 0.0    # time.monotonic() when start() set the capture thread going
        self._read_seq = 0       # sequence number of the last frame read()
        self._dropped = 0        # frames captured but never returned by read()
        self._error: SensorError | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.background_rgb: np.ndarray | None = None

    # -- subclass hooks --------------------------------------------------------------------
    @abc.abstractmethod
    def _open(self) -> None:
        """Open the device / file; raise SensorError if it cannot be opened."""

    @abc.abstractmethod
    def _grab(self) -> np.ndarray:
        """Block until the next frame and return it as (H, W, 3) uint8 RGB (a new array)."""

    def _close(self) -> None:
        """Release the device (called once the capture thread has stopped)."""

    @property
    def name(self) -> str:
        return type(self).__name__

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> "TactileSensor":
        """Open the device and start the capture thread (idempotent)."""
        if self._thread is not None:
            return self
        self._open()
        with self._cond:
            self._error, self._latest, self._seq, self._read_seq = None, None, 0, 0
            self._started_s = time.monotonic()
        self._stop.clear()
        self._thread = threading.Thread(target=self._capture_loop, name=f"{self.name}-capture", daemon=True)
        self._thread.start()
        return self

    def close(self) -> bool:
        """Stop the capture thread (bounded by close_timeout_s) and release the device.

        Returns True if the thread stopped in time. If it did not (a driver
        blocked inside a read), the device is left to the daemon thread rather
        than released under it, and later reads raise SensorError.
        """
        thread, self._thread = self._thread, None
        self._stop.set()
        stopped = True
        if thread is not None:
            thread.join(self.config.close_timeout_s)
            stopped = not thread.is_alive()
        with self._cond:
            if self._error is None:
                self._error = SensorError(f"{self.name} is closed; expected start() before reading")
            self._cond.notify_all()
        if stopped:
            self._close()
        return stopped

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # -- capture thread ----------------------------------------------------------------------
    def _fail(self, error: SensorError) -> None:
        with self._cond:
            if self._error is None:
                self._error = error
            self._cond.notify_all()

    def _capture_loop(self) -> None:
        identical, previous = 0, None
        limit = self.config.max_identical_frames
        while not self._stop.is_set():
            try:
                image = self._grab()
                check_rgb_image(image, name=f"{self.name} frame")
            except SensorError as exc:
                self._fail(exc)
                return
            except EquitacError as exc:  # a malformed frame from the device
                self._fail(SensorError(f"{self.name} delivered an unusable frame: {exc}"))
                return
            except Exception as exc:  # driver errors become SensorError, never a dead silent thread
                self._fail(SensorError(f"{self.name} capture failed: {type(exc).__name__}: {exc}"))
                return
            stamp = self._clock()
            if limit and previous is not None and image.shape == previous.shape and np.array_equal(image, previous):
                identical += 1
                if identical >= limit:
                    self._fail(SensorError(
                        f"{self.name} delivered {identical + 1} bit-identical frames in a row: the driver froze "
                        "(a live tactile camera always has sensor noise); expected changing frames"))
                    return
            else:
                identical = 0
            previous = image
            frame = TactileFrame(image, stamp)
            with self._cond:
                self._latest = frame
                self._seq += 1
                self._cond.notify_all()

    # -- consumers -----------------------------------------------------------------------------
    def read(self, timeout_s: float | None = None) -> TactileFrame:
        """The next frame not yet returned by read() (the newest one if several arrived).

        timeout_s: the most this call waits (s). None (the default) waits as
        the config says: until the first frame, up to start_timeout_s counted
        from start() opening the device (not from this call); after it, up
        to stall_timeout_s counted from this call. A number bounds this
        call's wait, before the first frame and after it alike (a real-time
        loop that must not block longer passes its own).
        Raises SensorError on disconnect, when no first frame arrived within
        the start-up wait, on a stall (no new frame within the wait once
        frames have arrived), or if the sensor was not started.
        """
        if self._thread is None and self._error is None:
            raise SensorError(f"{self.name} is not started; expected start() (or `with sensor:`) before read()")
        with self._cond:
            now = time.monotonic()
            starting = self._seq == 0  # nothing captured yet: the start-up wait applies
            if timeout_s is not None:
                timeout = float(timeout_s)
                deadline = now + timeout
            elif starting:
                timeout = self.config.start_timeout_s
                deadline = self._started_s + timeout
            else:
                timeout = self.config.stall_timeout_s
                deadline = now + timeout
            while self._seq == self._read_seq:
                if self._error is not None:
                    raise self._error
                left = deadline - time.monotonic()
                if left <= 0:
                    raise self._timeout_error(timeout, explicit=timeout_s is not None)
                self._cond.wait(left)
            self._dropped += self._seq - self._read_seq - 1
            self._read_seq = self._seq
            return cast(TactileFrame, self._latest)  # set before _seq advances

    def _timeout_error(self, timeout: float, explicit: bool) -> SensorError:
        """The SensorError of a read() that timed out (called with self._cond held)."""
        if self._seq > 0:
            return SensorError(f"{self.name} stalled: no new frame for {timeout:.3f} s "
                               f"(after {self._seq} frames); expected one at the sensor rate")
        since = time.monotonic() - self._started_s
        if explicit:
            return SensorError(f"{self.name} has delivered no frame yet: none within read(timeout_s={timeout:.3f}), "
                               f"{since:.3f} s after start(); expected the first frame within start_timeout_s = "
                               f"{self.config.start_timeout_s:.3f} s (read() without timeout_s waits that long)")
        return SensorError(f"{self.name} did not start: no first frame {since:.3f} s after start() "
                           f"(start_timeout_s = {timeout:.3f} s); expected a frame once the device runs")

    def latest(self) -> TactileFrame | None:
        """The newest frame without waiting (None before the first), with its capture time.

        Raises SensorError once the sensor failed or was closed. A frame that
        stopped updating keeps its timestamp, so consumers can see its age.
        """
        with self._cond:
            if self._error is not None:
                raise self._error
            return self._latest

    def capture_background(self, n_frames: int | None = None, timeout_s: float | None = None) -> np.ndarray:
        """Median of the next n_frames (default config.background_frames) with nothing touching the gel.

        Returns (H, W, 3) uint8 RGB (a new array) and keeps it as `background_rgb`:
        the normal reconstructor subtracts it. timeout_s is each read()'s
        (None: the start-up / stall waits of the config); raises SensorError
        like read().
        """
        n = self.config.background_frames if n_frames is None else int(n_frames)
        if n < 1:
            raise ConfigError(f"n_frames = {n}; expected >= 1 frames for the background")
        frames = np.stack([self.read(timeout_s).image for _ in range(n)])
        self.background_rgb = np.median(frames, axis=0).round().astype(np.uint8)
        return self.background_rgb

    # -- statistics ------------------------------------------------------------------------------
    @property
    def frames_captured(self) -> int:
        return self._seq

    @property
    def frames_dropped(self) -> int:
        """Frames captured but superseded before read() returned them (consumer too slow)."""
        return self._dropped
