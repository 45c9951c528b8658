"""Every rerun entity path the SDK logs, in one place (docs/visualise.md prints this table).

Timelines: `corrector_clock` (the corrector's clock, s: CorrectionResult.computed_at_s) for every
entity below; closed-loop episodes add `sim_time` (the simulator's time, s) for the scene. The 2D
overlays are children of the normal-map image, so a viewer draws them in its space.
"""
from __future__ import annotations

TIMELINE = "corrector_clock"
SIM_TIMELINE = "sim_time"

#: path -> (rerun archetype, what it holds)
ENTITIES: dict[str, tuple[str, str]] = {
    "tactile/frame": ("Image", "the raw tactile frame (RGB)"),
    "tactile/normals": ("Image", "the normal map as a colour image, (n + 1) / 2 per channel (flat gel pale blue)"),
    "tactile/normals/contact": ("SegmentationImage", "the contact mask (1 = contact)"),
    "tactile/normals/axis_estimated": ("LineStrips2D", "the object's axis as estimated: in-hand yaw -alpha_t from "
                                                       "the sensor x axis, through the contact's centroid"),
    "tactile/normals/axis_true": ("LineStrips2D", "the true axis when the caller knows it (simulation)"),
    "corrector/alpha_t_deg": ("Scalars", "target yaw estimated from the frame, deg"),
    "corrector/alpha_deg": ("Scalars", "correction applied to the chunk, deg"),
    "corrector/alpha_t_true_deg": ("Scalars", "true target yaw when known, deg"),
    "corrector/confidence": ("Scalars", "estimate confidence (output norm, 0..1)"),
    "corrector/contact_fraction": ("Scalars", "share of the pad in contact"),
    "corrector/status": ("TextLog", "status and message of every call (WARN when refused)"),
    "timings/reconstruct_ms": ("Scalars", "stage time, ms"),
    "timings/guard_ms": ("Scalars", "stage time, ms"),
    "timings/estimate_ms": ("Scalars", "stage time, ms"),
    "timings/correct_ms": ("Scalars", "stage time, ms"),
    "timings/total_ms": ("Scalars", "the whole correct() call, ms"),
    "world/chunk/base": ("LineStrips3D", "the base policy's chunk, TCP positions (world, m)"),
    "world/chunk/corrected": ("LineStrips3D", "the chunk sent, TCP positions (world, m)"),
    "world/chunk/corrected/tcp_axes": ("Arrows3D", "TCP frames of the chunk sent (x red, y green, z blue)"),
    "world/scene/<body>": ("Transform3D + Boxes3D", "closed-loop episodes: the MuJoCo bodies (held object, TCP, "
                                                    "fixtures) at sim_time"),
}

TIMING_STAGES = ("reconstruct", "guard", "estimate", "correct", "total")


def entities_markdown() -> str:
    """The entity table of docs/visualise.md (tests/test_viz_rerun.py checks the page against it)."""
    lines = ["| entity path | rerun archetype | what |", "|---|---|---|"]
    lines += [f"| `{path}` | {kind} | {what} |" for path, (kind, what) in ENTITIES.items()]
    return "\n".join(lines) + "\n"
