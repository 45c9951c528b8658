"""RerunLogger: CorrectionResults into a rerun recording, off the control loop's thread.

    logger = RerunLogger(save_path="session.rrd")      # or spawn=True: the rerun viewer
    tap = NormalMapTap.install(corrector)              # lets the logger draw each frame's normal map
    result = corrector.correct(chunk, frame)
    logger.log_result(result, frame=frame, normal_map=tap.take(), base_chunk=chunk)
    logger.close()                                     # drains the queue, flushes the file

log_result only puts references (the frame image copied) on a bounded queue and returns: a
worker thread owns the rerun RecordingStream and does every log call. A full queue drops the
item and counts it (`dropped`): the robot never waits for a viewer. Entity paths and the
timeline: equitac_sdk.viz.entities. Needs rerun-sdk (the [viz] extra).
"""
from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from equitac_sdk.errors import ConfigError, MissingDependencyError
from equitac_sdk.viz import draw
from equitac_sdk.viz.entities import SIM_TIMELINE, TIMELINE, TIMING_STAGES

VIZ_HINT = "pip install 'equitac-sdk[viz]' (rerun-sdk; with numpy 1: 'rerun-sdk[numpy1]')"


def import_rerun():
    """The rerun module, or MissingDependencyError naming the extra (one line)."""
    try:
        import rerun
    except ImportError as exc:
        raise MissingDependencyError(f"logging to rerun needs the 'viz' extra (rerun-sdk: {exc}): {VIZ_HINT}") from None
    return rerun


class NormalMapTap:
    """A reconstructor wrapper that keeps, per thread, the last NormalMap it returned (for a logger to draw).

    Everything else is forwarded to the wrapped reconstructor (set_background, background, ...).
    install(corrector) wraps corrector.reconstructor once (idempotent) and returns the tap;
    uninstall(corrector) puts the original back.
    """

    def __init__(self, reconstructor):
        self.__dict__["inner"] = reconstructor
        self.__dict__["_local"] = threading.local()

    def reconstruct(self, image):
        nm = self.inner.reconstruct(image)
        self._local.last = nm
        return nm

    def take(self):
        """This thread's last normal map since the previous take() (None if none), and forget it."""
        nm = getattr(self._local, "last", None)
        self._local.last = None
        return nm

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)

    def __setattr__(self, name, value):
        setattr(self.__dict__["inner"], name, value)

    @classmethod
    def install(cls, corrector) -> "NormalMapTap":
        rec = corrector.reconstructor
        if isinstance(rec, cls):
            return rec
        tap = cls(rec)
        corrector.reconstructor = tap
        return tap

    @staticmethod
    def uninstall(corrector) -> None:
        rec = corrector.reconstructor
        if isinstance(rec, NormalMapTap):
            corrector.reconstructor = rec.inner


@dataclass(frozen=True)
class _Item:
    kind: str          # "result" | "scene" | "flush"
    payload: Any


_STOP = object()


class RerunLogger:
    """Logs CorrectionResults (and optionally scene poses) to rerun from its own thread.

    save_path: write an .rrd file; spawn: start / connect the rerun viewer; recording: an existing
    rerun.RecordingStream to log into instead (e.g. a memory recording); at least one of the three.
    images_every: log the frame, normal map and contact every N results (scalars every result).
    max_queue: results waiting at most; beyond it they are dropped (counted in `dropped`).
    """

    def __init__(self, save_path=None, *, spawn: bool = False, recording=None, application_id: str = "equitac",
                 recording_id: str | None = None, images_every: int = 1, max_queue: int = 256,
                 axis_length_px: float | None = None):
        if save_path is None and not spawn and recording is None:
            raise ConfigError("RerunLogger needs save_path (an .rrd file), spawn=True (the viewer) or a recording")
        if isinstance(images_every, bool) or not isinstance(images_every, int) or images_every < 1:
            raise ConfigError(f"images_every is {images_every!r}; expected an int >= 1 (results per logged image)")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 1:
            raise ConfigError(f"max_queue is {max_queue!r}; expected an int >= 1")
        rr = import_rerun()
        self._rr = rr
        owns = recording is None
        if recording is None:
            recording = rr.RecordingStream(application_id, recording_id=recording_id)
            if save_path is not None:
                recording.save(str(save_path))
            if spawn:
                recording.spawn()
        self.recording = recording
        self._owns_recording = owns
        self.images_every = images_every
        self.axis_length_px = axis_length_px
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self._lock = threading.Lock()
        self.logged = 0
        self.dropped = 0
        self._results_seen = 0
        self._closed = False
        self._errors: list[BaseException] = []
        self._thread = threading.Thread(target=self._work, name="equitac-rerun-logger", daemon=True)
        self._thread.start()

    # -- producer side (the control loop's threads): never blocks -------------------------------
    def log_result(self, result, *, frame=None, normal_map=None, base_chunk=None, true_alpha_t_rad=None,
                   time_s: float | None = None) -> bool:
        """Queue one correct() call for logging; False if it was dropped (queue full or closed).

        frame: the TactileFrame or (H, W, 3) uint8 image it was given (copied); normal_map: its
        NormalMap (NormalMapTap.take()); base_chunk: the ActionChunk before correction;
        true_alpha_t_rad: the true target yaw when known; time_s: the timeline value (default
        result.computed_at_s, the corrector's clock).
        """
        if self._closed:
            return False
        with self._lock:
            k = self._results_seen
            self._results_seen += 1
        image = getattr(frame, "image", frame)
        with_images = k % self.images_every == 0
        payload = (result, np.array(image, copy=True) if (image is not None and with_images) else None,
                   normal_map if with_images else None, base_chunk, true_alpha_t_rad,
                   result.computed_at_s if time_s is None else float(time_s))
        return self._put(_Item("result", payload))

    def log_scene(self, time_s: float, poses: dict, sizes_m: dict | None = None) -> bool:
        """Queue the poses of named bodies (name -> (4, 4) T_world_body) at sim time time_s; sizes_m: half sizes."""
        return self._put(_Item("scene", (float(time_s), {k: np.array(v, dtype=np.float64) for k, v in poses.items()},
                                         dict(sizes_m or {}))))

    def _put(self, item) -> bool:
        try:
            self._queue.put_nowait(item)
            return True
        except queue.Full:
            with self._lock:
                self.dropped += 1
            return False

    def close(self, timeout_s: float = 30.0) -> None:
        """Log everything queued, stop the worker, flush the recording. Raises the worker's first error."""
        if not self._closed:
            self._closed = True
            self._queue.put(_STOP)
            self._thread.join(timeout_s)
            try:
                self.recording.flush()
                if self._owns_recording:
                    self.recording.disconnect()  # ends the file (its footer) / the viewer connection
            except Exception:  # a viewer that went away: nothing left to flush into
                pass
        if self._errors:
            raise self._errors[0]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- worker side -------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            try:
                if item.kind == "result":
                    self._log_result(*item.payload)
                else:
                    self._log_scene(*item.payload)
                self.logged += 1
            except Exception as exc:  # keep logging the rest; close() reports the first failure
                if not self._errors:
                    self._errors.append(exc)

    def _log_result(self, result, image, normal_map, base_chunk, true_alpha_t_rad, t) -> None:
        rr, rec = self._rr, self.recording
        if t is None:
            t = 0.0
        rec.reset_time()  # a result is on the corrector's clock only (the scene's sim_time is not carried over)
        rec.set_time(TIMELINE, duration=float(t))
        if image is not None:
            rec.log("tactile/frame", rr.Image(image))
        if normal_map is not None:
            rec.log("tactile/normals", rr.Image(draw.normals_rgb_u8(normal_map.normals)))
            rec.log("tactile/normals/contact", rr.SegmentationImage(normal_map.contact_mask.astype(np.uint8)))
            if result.alpha_t_rad is not None:
                seg = draw.axis_segment_px(normal_map.contact_mask, -result.alpha_t_rad, self.axis_length_px)
                rec.log("tactile/normals/axis_estimated", rr.LineStrips2D([seg], colors=[(255, 200, 0)],
                                                                          radii=1.5))
            if true_alpha_t_rad is not None:
                seg = draw.axis_segment_px(normal_map.contact_mask, -float(true_alpha_t_rad), self.axis_length_px)
                rec.log("tactile/normals/axis_true", rr.LineStrips2D([seg], colors=[(0, 255, 120)], radii=1.0))
        if result.alpha_t_rad is not None:
            rec.log("corrector/alpha_t_deg", rr.Scalars(math.degrees(result.alpha_t_rad)))
        if true_alpha_t_rad is not None:
            rec.log("corrector/alpha_t_true_deg", rr.Scalars(math.degrees(float(true_alpha_t_rad))))
        rec.log("corrector/alpha_deg", rr.Scalars(math.degrees(result.alpha_rad)))
        if result.confidence is not None and math.isfinite(result.confidence):
            rec.log("corrector/confidence", rr.Scalars(float(result.confidence)))
        if result.contact_fraction is not None:
            rec.log("corrector/contact_fraction", rr.Scalars(float(result.contact_fraction)))
        level = "INFO" if result.status.applied else "WARN"
        rec.log("corrector/status", rr.TextLog(f"{result.status.value}: {result.message}", level=level))
        for stage in TIMING_STAGES:
            if stage in result.timings_ms:
                rec.log(f"timings/{stage}_ms", rr.Scalars(float(result.timings_ms[stage])))
        corrected = getattr(result.chunk, "T_world_tcp", None)
        if base_chunk is not None:
            rec.log("world/chunk/base", rr.LineStrips3D([draw.chunk_positions(base_chunk.T_world_tcp)],
                                                        colors=[(160, 160, 160)]))
        if corrected is not None:
            rec.log("world/chunk/corrected", rr.LineStrips3D([draw.chunk_positions(corrected)],
                                                             colors=[(255, 140, 0)]))
            origins, vectors, colours = draw.tcp_axes(corrected)
            rec.log("world/chunk/corrected/tcp_axes", rr.Arrows3D(origins=origins, vectors=vectors, colors=colours))

    def _log_scene(self, t, poses, sizes) -> None:
        rr, rec = self._rr, self.recording
        rec.reset_time()
        rec.set_time(SIM_TIMELINE, duration=t)
        for name, T in poses.items():
            path = f"world/scene/{name}"
            rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            if name in sizes:
                rec.log(f"{path}/shape", rr.Boxes3D(half_sizes=[sizes[name]]), static=True)
