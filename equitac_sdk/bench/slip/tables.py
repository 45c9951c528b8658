"""The tables `equitac bench slip` prints, from a SlipReport (a saved run re-prints the same)."""
from __future__ import annotations

from equitac_sdk.bench.report import print_table
from equitac_sdk.bench.slip.schema import SlipReport


def _mm(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def print_slip_tables(report: SlipReport) -> None:
    """Per object: translation error on observable directions (network yaw, true yaw), observability, yaw."""
    p = report.protocol
    rows = []
    registered = p.pad_shift.yaw_window_deg > 0
    for name, r in report.objects.items():
        t, o = r.translation, r.translation_true_yaw
        rows.append([name, r.trained_on, r.n_frames, f"{t.observable_share:.2f}", _mm(t.error_mean_mm),
                     _mm(t.error_p95_mm), _mm(t.error_max_mm), _mm(t.vector_error_mean_mm),
                     _mm(t.unobserved_true_slip_mean_mm), _mm(o.error_mean_mm), _mm(o.error_p95_mm),
                     f"{r.yaw.error_mean_deg:.2f}",
                     *([f"{r.yaw.registered_error_mean_deg:.2f}", f"{r.yaw.registered_error_p95_deg:.2f}"]
                       if registered else []),
                     f"{r.yaw.half_correct_share:.2f}", f"{r.latency_ms.p50_ms:.2f}"])
    slips = (f"slips of {p.min_shift_mm:g}-{p.max_shift_mm:g} mm" if p.min_shift_mm > 0
             else f"slips up to {p.max_shift_mm:g} mm")
    print_table(f"slip, open loop ({report.mode} run): {slips}, yaws in "
                f"+-{p.max_yaw_rad * 180 / 3.141592653589793:.0f} deg; translation error (mm) along the directions "
                "reported observable" + (f"; pad shift {p.pad_shift.max_shift_mm:g} mm search, yaw registered "
                                          f"+-{p.pad_shift.yaw_window_deg:g} deg" if registered else ""),
                ["object", "yaw net of", "frames", "observable", "mean", "p95", "max", "2-D mean", "unobs. slip",
                 "true-yaw mean", "true-yaw p95", "yaw err deg", *(["reg. yaw err", "reg. p95"] if registered else []),
                 "half ok", "p50 ms"], rows)
    mean_i = report.table_i_error_mean_mm
    if mean_i is not None:
        print(f"Table I objects: mean translation error {mean_i:.3f} mm on observable directions; aim <= "
              f"{report.aim_mean_error_mm:g} mm: {'met' if report.aim_met else 'NOT met'}")
    print("observable: share of the contact's principal axes reported observable (the others are reported 0 and "
          "never corrected); unobs. slip: mean true slip along those; 2-D mean: |d - d_true| where both axes are "
          "observable; true-yaw: the registration given the rendered yaw; yaw err: |alpha_t error| (mod 180 deg); "
          "half ok: the registration's half turn right; p50 ms: PadShiftEstimator.estimate() per frame" +
          ("; reg. yaw err: alpha_t registered with the shift (register_yaw), the shift estimated at it, "
           "p50 ms both" if registered else ""))
