"""The live view: sensor -> corrector -> one panel per frame -> a window, a video or a PNG sequence.

Each frame goes through TactileCorrector.correct() exactly as in a robot loop
(a one-pose identity chunk stands in for the policy's), so the status shown
(applied, unknown_object, background_mismatch, ...) is the one a robot would
get. The panel (live.panel) shows the frame, the normal map with the
estimated in-hand yaw (-alpha_t, drawn from the canonical orientation's
horizontal) and the contact mask with the status and the correction held.
"""
from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from equitac_sdk.errors import ConfigError, MissingDependencyError
from equitac_sdk.live.panel import GREEN, RED, YELLOW, tactile_panel


class LastMapRecorder:
    """A NormalReconstructor wrapper that keeps the last NormalMap it returned (for drawing)."""

    def __init__(self, reconstructor):
        self.inner = reconstructor
        self.last = None

    def reconstruct(self, image):
        self.last = self.inner.reconstruct(image)
        return self.last


class PngSequenceSink:
    """Writes panels as DIR/live_00000.png, ... (RGB panels, PNG as OpenCV writes it)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.count = 0

    def write(self, panel_rgb) -> None:
        path = self.folder / f"live_{self.count:05d}.png"
        if not cv2.imwrite(str(path), np.ascontiguousarray(panel_rgb[..., ::-1])):
            raise ConfigError(f"could not write {path}; expected a writable folder")
        self.count += 1

    def close(self) -> None:
        pass


class VideoSink:
    """Writes panels to a video file (.mp4 with the mp4v codec, .avi with MJPG) at fps_hz."""

    def __init__(self, path, fps_hz: float = 25.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps_hz = float(fps_hz)
        self._writer: Any = None  # cv2.VideoWriter once the first panel fixes the size
        self.count = 0

    def write(self, panel_rgb) -> None:
        if self._writer is None:
            fourcc = cv2.VideoWriter.fourcc(*("MJPG" if self.path.suffix.lower() == ".avi" else "mp4v"))
            h, w = panel_rgb.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps_hz, (w, h))
            if not self._writer.isOpened():
                raise ConfigError(f"OpenCV cannot write video {self.path}; expected a .mp4 or .avi path "
                                  "(or use a folder for a PNG sequence)")
        self._writer.write(np.ascontiguousarray(panel_rgb[..., ::-1]))
        self.count += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()


class WindowSink:
    """An OpenCV window (needs an OpenCV build with GUI support; the headless wheel has none)."""

    def __init__(self, title: str = "equitac live"):
        self.title = title
        self.count = 0
        self.quit = False
        try:
            cv2.namedWindow(self.title, cv2.WINDOW_AUTOSIZE)
        except cv2.error as exc:
            raise MissingDependencyError("this OpenCV build has no GUI (opencv-python-headless): run with "
                                         "--headless --out live.mp4, or pip install opencv-python") from exc

    def write(self, panel_rgb) -> None:
        cv2.imshow(self.title, np.ascontiguousarray(panel_rgb[..., ::-1]))
        self.count += 1
        self.quit = (cv2.waitKey(1) & 0xFF) in (ord("q"), 27)

    def close(self) -> None:
        cv2.destroyWindow(self.title)


def sink_for(out, fps_hz: float = 25.0):
    """A video sink for a path ending in a video suffix, else a PNG-sequence sink in that folder."""
    p = Path(out)
    return VideoSink(p, fps_hz) if p.suffix.lower() in (".mp4", ".avi") else PngSequenceSink(p)


def result_panel(frame_rgb, normal_map, result) -> np.ndarray:
    """The live panel of one correct() result."""
    axes = []
    if result.alpha_t_rad is not None and math.isfinite(result.alpha_t_rad):
        yaw = -result.alpha_t_rad
        axes.append((yaw, GREEN if result.applied else YELLOW, f"estimated yaw {math.degrees(yaw):+.1f} deg"))
    lines = [result.status.value,
             f"correction {math.degrees(result.alpha_rad):+.1f} deg",
             f"confidence {result.confidence:.2f}" if result.confidence is not None else "confidence -",
             f"{result.timings_ms.get('total', float('nan')):.1f} ms"]
    return tactile_panel(frame_rgb, normal_map, axes=axes, lines=lines,
                         status_colour=GREEN if result.applied else RED)


def frame_line(index: int, result) -> str:
    """One printed line per correct() result: frame index, status, alpha_t and alpha in deg, confidence, time.

    alpha_t: the target yaw estimated from this frame (rad -> deg, "-" when none,
    e.g. no_contact); alpha: the correction held after this call (deg). The panel's
    "estimated yaw" is -alpha_t.
    """
    alpha_t = result.alpha_t_rad
    alpha_t_text = f"{math.degrees(alpha_t):+.1f} deg" if alpha_t is not None and math.isfinite(alpha_t) else "-"
    confidence = f"{result.confidence:.2f}" if result.confidence is not None else "-"
    alpha_text = f"{math.degrees(result.alpha_rad):+.1f} deg"
    return (f"frame {index}: {result.status.value}, alpha_t {alpha_t_text}, alpha {alpha_text}, "
            f"confidence {confidence}, {result.timings_ms.get('total', float('nan')):.1f} ms")


@dataclass
class LiveSummary:
    """Frames shown, statuses seen (name -> count), correct() time per frame (ms)."""

    frames: int = 0
    statuses: Counter = field(default_factory=Counter)
    correct_ms: list = field(default_factory=list)

    def line(self) -> str:
        ms = np.percentile(self.correct_ms, 50) if self.correct_ms else float("nan")
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items()))
        return f"{self.frames} frames: {counts}; correct() p50 {ms:.1f} ms"


class NullSink:
    """No panels (a live session that only logs to rerun)."""

    def write(self, panel_rgb) -> None:
        pass

    def close(self) -> None:
        pass


def run_live(sensor, corrector, sink, *, max_frames: int | None = None, duration_s: float | None = None,
             progress=print, progress_every: int = 25, print_every: int = 1, logger=None) -> LiveSummary:
    """Read frames from a started sensor until max_frames / duration_s / the window is closed; returns counts.

    progress (None: silent) gets frame_line() of frame 0 and of every print_every-th
    frame after it (0: none), and the running summary every progress_every frames.
    The corrector's reconstructor is wrapped (LastMapRecorder) for the duration to draw its normal map.
    logger: an equitac_sdk.viz.RerunLogger getting every result with its frame and normal map.
    """
    if print_every < 0 or progress_every < 1:
        raise ConfigError(f"print_every {print_every} / progress_every {progress_every}: expected >= 0 / >= 1 frames")
    from equitac_sdk.chunk import ActionChunk

    if max_frames is None and duration_s is None and not isinstance(sink, WindowSink):
        raise ConfigError("a headless live view needs --max-frames or --seconds; expected a limit")
    chunk = ActionChunk.from_matrices(np.eye(4)[None])
    recorder = LastMapRecorder(corrector.reconstructor)
    inner, corrector.reconstructor = corrector.reconstructor, recorder
    summary = LiveSummary()
    t_end = None if duration_s is None else time.monotonic() + float(duration_s)
    try:
        while (max_frames is None or summary.frames < max_frames) and (t_end is None or time.monotonic() < t_end):
            frame = sensor.read()
            recorder.last = None
            result = corrector.correct(chunk, frame)
            summary.frames += 1
            summary.statuses[result.status.value] += 1
            summary.correct_ms.append(result.timings_ms.get("total", float("nan")))
            nm = recorder.last if recorder.last is not None else inner.reconstruct(frame.image)
            if logger is not None:
                logger.log_result(result, frame=frame, normal_map=nm, base_chunk=chunk)
            if not isinstance(sink, NullSink):
                sink.write(result_panel(frame.image, nm, result))
            if progress is not None and print_every and (summary.frames - 1) % print_every == 0:
                progress(f"  [live] {frame_line(summary.frames - 1, result)}")
            if progress is not None and summary.frames % progress_every == 0:
                progress(f"  [live] {summary.line()}")
            if getattr(sink, "quit", False):
                break
    finally:
        corrector.reconstructor = inner
        sink.close()
    return summary
