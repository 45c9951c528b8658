"""Pure geometry: SO(2) angles and the double-angle code, SE(3) rotations and
pose formats, and rotation of tactile vector fields. No I/O, no state."""
