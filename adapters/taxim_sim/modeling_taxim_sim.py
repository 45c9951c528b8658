"""TaximSimTactileSensor: simulated GelSight frames of an object at a settable in-hand yaw.

Closed-loop tests and examples drive it like a real sensor: the object sits
in the hand at `in_hand_yaw_rad`; a simulated robot turns it by calling
`set_in_hand_yaw` (or `rotate_in_hand`), and `set_contact(False)` lifts it off
the gel (frames become the no-contact background). Frames are Taxim renders
from the real GelSight calibration (equitac_sdk.sim.TaximRenderer), served at
`rate_hz` with fresh sensor noise on every frame. taxim / jax load on start(),
which also renders the first frame and draws the noise bank; a first frame
still slower than stall_timeout_s (a loaded machine) is covered by
start_timeout_s, not reported as a stall.
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from equitac_sdk.adapters.sensor_base import TactileSensor
from equitac_sdk.configuration import coerce_config
from equitac_sdk.adapters.taxim_sim.configuration_taxim_sim import TaximSimSensorConfig
from equitac_sdk.errors import ConfigError, NonFiniteError

#: noise fields drawn once and cycled (see TaximSimTactileSensor._next_noise)
NOISE_BANK = 32


class TaximSimTactileSensor(TactileSensor):
    """Taxim-rendered frames served like a camera (see TaximSimSensorConfig).

    renderer: an equitac_sdk.sim.TaximRenderer to share (e.g. with a dataset
    generator); default one built from the config.
    """

    config: TaximSimSensorConfig

    def __init__(self, config: TaximSimSensorConfig | dict | None = None, renderer=None, **kwargs):
        cfg = coerce_config(config, TaximSimSensorConfig)
        if cfg.noise_std == 0 and cfg.max_identical_frames > 0:
            raise ConfigError("noise_std = 0 makes every frame of a still object identical, which the sensor "
                              "contract reports as a frozen driver; expected noise_std > 0 or max_identical_frames = 0")
        super().__init__(cfg, **kwargs)
        from equitac_sdk.sim import get_object

        self.spec = get_object(cfg.object_name)
        self._renderer = renderer
        self._state_lock = threading.Lock()
        self._yaw = float(cfg.initial_yaw_rad)
        self._contact = True
        self._press_mm = self.spec.check_press_depth(
            self.spec.press_depth_mm if cfg.press_depth_mm is None else cfg.press_depth_mm)
        self._cache: dict = {}
        self._background: np.ndarray | None = None
        self._rng = np.random.default_rng(cfg.seed)
        self._noise_bank: np.ndarray | None = None
        self._noise_index = 0
        self._next_due_s: float | None = None

    @property
    def name(self) -> str:
        return f"TaximSimTactileSensor({self.config.object_name!r})"

    # -- the simulated world -------------------------------------------------------------------
    @property
    def in_hand_yaw_rad(self) -> float:
        """Object yaw in the hand, CCW about sensor +z, rad (0 = as in the demonstrations)."""
        with self._state_lock:
            return self._yaw

    def set_in_hand_yaw(self, yaw_rad: float) -> None:
        if not math.isfinite(float(yaw_rad)):
            raise NonFiniteError(f"yaw_rad is {yaw_rad}; expected a finite angle in rad")
        with self._state_lock:
            self._yaw = float(yaw_rad)

    def rotate_in_hand(self, delta_rad: float) -> float:
        """Turn the object in the hand by delta_rad; returns the new yaw (rad)."""
        with self._state_lock:
            self._yaw += float(delta_rad)
            return self._yaw

    @property
    def press_depth_mm(self) -> float:
        """How far the object is pressed into the gel now, mm (the grip force)."""
        with self._state_lock:
            return self._press_mm

    def set_press_depth(self, press_depth_mm: float) -> None:
        """Press the object this far into the gel (mm): a lighter or firmer grip.

        InputError for a depth the object cannot take (not finite, <= 0, or its floor would touch the gel).
        """
        depth = self.spec.check_press_depth(press_depth_mm)
        with self._state_lock:
            self._press_mm = depth

    def set_contact(self, contact: bool) -> None:
        """False: nothing touches the gel (frames are the background)."""
        with self._state_lock:
            self._contact = bool(contact)

    def read_after_change(self, timeout_s: float | None = None):
        """The first frame rendered after the last set_* call (a TactileFrame).

        When a set_* call returns, at most two frames show the old state: the
        newest one not yet read, and one being rendered. read() skips older
        ones, so the third read() is rendered with the new state.
        """
        for _ in range(2):
            self.read(timeout_s)
        return self.read(timeout_s)

    def capture_background_now(self, n_frames: int | None = None):
        """Lift the object, capture_background(), put it back: (H, W, 3) uint8 RGB.

        What a user does on a real sensor (nothing on the gel, capture),
        for the reconstructor's set_background().
        """
        with self._state_lock:
            was = self._contact
        self.set_contact(False)
        try:
            self.read_after_change()
            return self.capture_background(n_frames)
        finally:
            self.set_contact(was)

    # -- rendering ------------------------------------------------------------------------------
    def _grid_yaw(self, yaw: float) -> float:
        step = self.config.yaw_grid_rad
        return yaw if step == 0 else round(yaw / step) * step

    def render_clean(self, yaw_rad: float | None = None, contact: bool | None = None) -> np.ndarray:
        """Noise-free (H, W, 3) uint8 RGB frame at a yaw (cached on the yaw grid)."""
        with self._state_lock:
            yaw = self._yaw if yaw_rad is None else float(yaw_rad)
            touching = self._contact if contact is None else bool(contact)
            press = self._press_mm
        r = self.renderer
        if not touching:
            if self._background is None:
                self._background = r.background()
            return self._background
        key = (self._grid_yaw(yaw), press)
        img = self._cache.get(key)
        if img is None:
            img, _ = r.render_object(self.spec, yaw_rad=key[0], offset_mm=self.config.offset_mm, press_depth_mm=press)
            self._cache[key] = img
        return img

    @property
    def renderer(self):
        if self._renderer is None:
            from equitac_sdk.sim import TaximRenderer

            cfg = self.config
            self._renderer = TaximRenderer(calib=cfg.calib, out_hw_px=cfg.out_hw_px, render_hw_px=cfg.render_hw_px)
        return self._renderer

    def prerender(self, yaws_rad) -> None:
        """Render (and cache) the frames of these yaws now, so the first frames at them are on time."""
        for yaw in yaws_rad:
            self.render_clean(yaw_rad=float(yaw), contact=True)

    # -- TactileSensor ----------------------------------------------------------------------------
    def _open(self) -> None:
        clean = self.render_clean()  # builds and compiles Taxim (first call ~1-2 s) before frames are promised
        if self.config.noise_std > 0:
            self._noise_bank_for(clean.shape)  # and the noise bank (tenths of a s), not in the first frame
        self._next_due_s = None

    def _grab(self) -> np.ndarray:
        period = 1.0 / self.config.rate_hz
        now = time.monotonic()
        if self._next_due_s is None:
            self._next_due_s = now
        if self._next_due_s > now:
            time.sleep(self._next_due_s - now)
        self._next_due_s = max(self._next_due_s + period, time.monotonic() - period)
        clean = self.render_clean()
        if self.config.noise_std == 0:
            return clean.copy()
        return np.clip(clean + self._next_noise(clean.shape), 0, 255).astype(np.uint8)

    def _next_noise(self, shape) -> np.ndarray:
        """(H, W, 3) int16 Gaussian noise (rounded), a different field every frame.

        Drawn from a bank of NOISE_BANK fields made once (a fresh normal draw
        per frame costs several ms on a CPU, which a simulated sensor must not
        steal from the corrector it is feeding); never the same field twice
        in a row, so consecutive frames always differ like a real camera's.
        """
        bank = self._noise_bank_for(shape)
        step = int(self._rng.integers(1, NOISE_BANK))
        self._noise_index = (self._noise_index + step) % NOISE_BANK
        return bank[self._noise_index]

    def _noise_bank_for(self, shape) -> np.ndarray:
        """(NOISE_BANK, H, W, 3) int16 noise fields for frames of `shape`, drawn once (again if the shape changes)."""
        if self._noise_bank is None or self._noise_bank.shape[1:] != tuple(shape):
            draws = self._rng.normal(0.0, self.config.noise_std, size=(NOISE_BANK, *shape))
            self._noise_bank = np.rint(draws).astype(np.int16)
            self._noise_index = 0
        return self._noise_bank
