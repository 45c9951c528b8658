"""What `equitac bench slip` runs: objects, shifts, yaws, estimators, as data (units in the names).

Per object: canonical frames (yaw 0, small contact jitter; the first centred) are the references the
pad-shift stage registers against, and, for a learned yaw, the frames its estimator is trained on;
test frames re-render the object at random in-hand yaws (uniform on the full circle) and random
slips (uniform on a disc of max_shift_mm; a slip may carry part of the object off the pad), with the
sensor noise of the simulated set. Every frame is reconstructed by the shipped reconstructor, as a
user's pipeline does. The unseen screws are estimated with the training screw's network and
referenced on their own canonical frames (the references are the object's, the network is not).

FULL_SLIP_PROTOCOL is the documented run (docs/slip.md); QUICK_SLIP_PROTOCOL is `make test`'s
smoke run (one object, a few frames, the shipped bundle's estimator: seconds; its numbers mean little).
"""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from equitac_sdk.configuration import EquitacConfig
from equitac_sdk.estimation.pad_shift import PadShiftConfig
from equitac_sdk.sim.dataset import DEFAULT_NOISE_STD, SIM_CONTACT_THRESHOLD_RGB_LEVELS
from equitac_sdk.sim.objects import DEMO_OBJECT, OBJECTS, TABLE_I_OBJECTS, TABLE_II_OBJECTS

#: issue 23's aim: mean translation error on observable directions of the Table I objects, mm
AIM_MEAN_ERROR_MM = 0.15
#: the unseen screws, estimated with this object's network (Table II's protocol)
UNSEEN_TRAINED_ON = "screw_train"


class SlipProtocol(EquitacConfig):
    """Every setting of one `bench slip` run.

    objects: sim registry names, in table order.
    yaw_source: "network": each object's equivariant estimator (the shipped bundle's for DEMO_OBJECT,
        trained on the canonical frames otherwise; unseen screws: the training screw's);
        "bundle_only": the shipped bundle's estimator for every object (quick).
    max_shift_mm: radius of the disc the test slips are drawn from, mm (uniform in area on the annulus
        min_shift_mm..max_shift_mm).
    min_shift_mm: inner radius of that annulus, mm (0: the whole disc).
    max_yaw_rad: test yaws uniform in [-max_yaw_rad, max_yaw_rad), rad (pi: the full circle).
    render_hw_px: Taxim's internal render size (None: the calibration's 480 x 640).
    slid_training_frames: learned yaw estimators also train on this many frames of the canonical grasp slid
        1.5-5 mm along the pad in random directions (yaw 0; what the closed loop's EquiTac (slip + yaw)
        trains on, bench.closed_loop.estimator.slid_canonical_frames); 0: the canonical frames only. The
        pad-shift references stay the canonical frames.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    objects: tuple[str, ...]
    table_i_objects: tuple[str, ...] = TABLE_I_OBJECTS
    yaw_source: Literal["network", "bundle_only"] = "network"
    n_canonical_frames: int = Field(default=5, gt=0)
    canonical_max_offset_mm: float = Field(default=0.3, ge=0)
    canonical_seed: int = Field(default=0, ge=0)
    n_test_frames: int = Field(default=40, gt=0)
    test_seed: int = Field(default=23, ge=0)
    max_shift_mm: float = Field(default=3.0, gt=0, le=7.0)
    min_shift_mm: float = Field(default=0.0, ge=0)
    max_yaw_rad: float = Field(default=3.141592653589793, gt=0, le=3.141592653589793)
    noise_std: float = Field(default=DEFAULT_NOISE_STD, ge=0)
    contact_threshold_rgb_levels: float = SIM_CONTACT_THRESHOLD_RGB_LEVELS
    render_out_hw_px: tuple[int, int] = (240, 320)
    render_hw_px: tuple[int, int] | None = None
    train_threads: int = Field(default=1, gt=0)
    training_seed: int = Field(default=0, ge=0)
    pad_shift: PadShiftConfig = PadShiftConfig()
    slid_training_frames: int = Field(default=0, ge=0, le=100)
    aim_mean_error_mm: float = AIM_MEAN_ERROR_MM

    @model_validator(mode="after")
    def _check(self):
        unknown = [o for o in self.objects if o not in OBJECTS]
        if unknown or not self.objects:
            raise ValueError(f"unknown objects {unknown}; expected some of {sorted(OBJECTS)}")
        if len(set(self.objects)) != len(self.objects):
            raise ValueError(f"objects {list(self.objects)} repeat a name; expected each once")
        if self.min_shift_mm >= self.max_shift_mm:
            raise ValueError(f"min_shift_mm {self.min_shift_mm} is not below max_shift_mm {self.max_shift_mm}; "
                             "expected an annulus of slips")
        if self.slid_training_frames and self.yaw_source != "network":
            raise ValueError(f"slid_training_frames {self.slid_training_frames} with yaw_source "
                             f"{self.yaw_source!r}: nothing is trained; expected yaw_source 'network'")
        return self

    def trained_on(self, name: str) -> str:
        """The object whose canonical frames the yaw estimator of `name` is trained on."""
        if self.yaw_source == "bundle_only":
            return DEMO_OBJECT
        return UNSEEN_TRAINED_ON if name in TABLE_II_OBJECTS and name not in self.table_i_objects else name


FULL_SLIP_PROTOCOL = SlipProtocol(objects=TABLE_I_OBJECTS + tuple(o for o in TABLE_II_OBJECTS
                                                                   if o not in TABLE_I_OBJECTS))

QUICK_SLIP_PROTOCOL = SlipProtocol(objects=(DEMO_OBJECT,), yaw_source="bundle_only", n_canonical_frames=2,
                                   n_test_frames=4, render_hw_px=(240, 320))
