"""Which estimator precision a bundle runs, and the accuracy record that lets an int8 estimator ship.

An int8 estimator (onnxruntime static quantization, written by
equitac_sdk.training.quantize_estimator) is about 1.6x faster than fp32 on an
AVX2 core, but quantization can move the decoded yaw (with 8-bit weights on a
CPU without VNNI the u8 x s8 products saturate and the yaw moved by 2.6 deg).
So a bundle records, beside the int8 file, what was measured on frames the
quantizer never saw, against the gate below; the int8 model is written only if
it passed, and `equitac doctor` prints the record. Runtime only: pydantic, no onnx.
"""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Precision = Literal["fp32", "int8"]
PRECISIONS: tuple[str, ...] = ("fp32", "int8")


class QuantizationGate(BaseModel):
    """What an int8 estimator must show against its fp32 original to be kept (deg).

    max_mean_error_increase_deg: int8 mean |yaw error| at most fp32's plus this, on the check frames.
    max_frame_shift_deg: no check frame's int8 yaw further than this from fp32's.
    max_equivariance_error_deg: turning a check input by 90 deg turns the int8 yaw by 90 deg within this.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    max_mean_error_increase_deg: float = Field(default=0.05, ge=0.0)
    max_frame_shift_deg: float = Field(default=1.0, gt=0.0)
    max_equivariance_error_deg: float = Field(default=0.5, gt=0.0)


class QuantizationRecord(BaseModel):
    """What quantizing one estimator measured, stored in the bundle manifest (`quantization`).

    Errors are |decoded yaw - truth| in deg over `check_frames` inputs the calibration never saw
    (`check_source` says which); shifts are |int8 yaw - fp32 yaw|; equivariance is
    |yaw(turned 90 deg input) - (yaw - 90 deg)|, max over the check inputs. `machine` and the latencies
    are where the check ran (int8 speed depends on the CPU: VNNI or not).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    scheme: str = Field(description="How the weights and activations were quantized.")
    calibration_inputs: int = Field(ge=1, description="Network inputs the activation ranges were calibrated on.")
    calibration_source: str
    check_frames: int = Field(ge=1)
    check_source: str
    fp32_mean_error_deg: float = Field(ge=0.0)
    int8_mean_error_deg: float = Field(ge=0.0)
    max_shift_deg: float = Field(ge=0.0)
    mean_shift_deg: float = Field(ge=0.0)
    int8_equivariance_max_deg: float = Field(ge=0.0)
    fp32_equivariance_max_deg: float = Field(ge=0.0)
    fp32_ms: float | None = Field(default=None, description="Median single-frame network run, ms, one thread.")
    int8_ms: float | None = None
    machine: str = ""
    gate: QuantizationGate = Field(default_factory=QuantizationGate)
    passed: bool
    reasons: tuple[str, ...] = Field(default=(), description="Why the gate refused it (empty when passed).")

    def summary(self) -> str:
        """One line: the figures against the gate."""
        speed = (f"; {self.int8_ms:.2f} vs {self.fp32_ms:.2f} ms fp32 on {self.machine or 'this machine'}"
                 if self.int8_ms is not None and self.fp32_ms is not None else "")
        verdict = "passed" if self.passed else "refused: " + "; ".join(self.reasons)
        return (f"int8 on {self.check_frames} check frames ({self.check_source}): mean error "
                f"{self.int8_mean_error_deg:.3f} vs {self.fp32_mean_error_deg:.3f} deg fp32 (gate +"
                f"{self.gate.max_mean_error_increase_deg:g}), max shift {self.max_shift_deg:.3f} deg (gate "
                f"{self.gate.max_frame_shift_deg:g}), 90 deg equivariance {self.int8_equivariance_max_deg:.3f} deg "
                f"(gate {self.gate.max_equivariance_error_deg:g}){speed}: {verdict}")


def gate_reasons(fp32_mean_error_deg: float, int8_mean_error_deg: float, max_shift_deg: float,
                 int8_equivariance_max_deg: float, gate: QuantizationGate) -> list[str]:
    """Why an int8 estimator fails the gate ([] when it passes). Pure: the figures in, the verdict out."""
    reasons = []
    if not int8_mean_error_deg <= fp32_mean_error_deg + gate.max_mean_error_increase_deg:
        reasons.append(f"mean error {int8_mean_error_deg:.3f} deg exceeds fp32's {fp32_mean_error_deg:.3f} + "
                       f"{gate.max_mean_error_increase_deg:g} deg")
    if not max_shift_deg <= gate.max_frame_shift_deg:
        reasons.append(f"a frame's yaw moved {max_shift_deg:.3f} deg from fp32 (limit {gate.max_frame_shift_deg:g})")
    if not int8_equivariance_max_deg <= gate.max_equivariance_error_deg:
        reasons.append(f"a 90 deg turn is off by up to {int8_equivariance_max_deg:.3f} deg (limit "
                       f"{gate.max_equivariance_error_deg:g})")
    return reasons
