"""The paper's angle-estimation figures (EquiTac, section "Model Evaluations"), as data.

Kept apart from the benchmark code so the numbers the simulation is compared
with are written down once, exactly as printed in the paper (real robot, real
GelSight), and never computed or edited by the benchmark. Units: deg, mean
absolute angle error over 100 random orientations per object.
"""
from __future__ import annotations

#: Column label of each simulated object in the paper's tables.
OBJECT_LABELS: dict[str, str] = {
    "brush": "Brush",
    "coin": "Coin",
    "key": "Keys",
    "screw_train": "Screw",
    "screw_test_1": "Test 1",
    "screw_test_2": "Test 2",
    "screw_test_3": "Test 3",
    "screw_test_4": "Test 4",
}

#: Table II calls the training screw's column "Training".
TABLE_II_LABELS: dict[str, str] = {**OBJECT_LABELS, "screw_train": "Training"}

#: Table I, rows by paper configuration: per-object mean error (deg).
PAPER_TABLE_I_DEG: dict[str, dict[str, float]] = {
    "full": {"brush": 2.7, "coin": 2.4, "key": 3.0, "screw_train": 3.7},
    "no_normal_map": {"brush": 29.2, "coin": 26.3, "key": 30.4, "screw_train": 23.8},
    "no_equivariance": {"brush": 10.5, "coin": 19.6, "key": 13.3, "screw_train": 10.5},
    "no_augmentation": {"brush": 9.3, "coin": 12.5, "key": 7.6, "screw_train": 8.3},
}

#: Table I "Mean" column as printed (the paper rounds its own mean; 2.95 is printed 2.9).
PAPER_TABLE_I_MEAN_DEG: dict[str, float] = {
    "full": 2.9,
    "no_normal_map": 27.4,
    "no_equivariance": 13.5,
    "no_augmentation": 9.4,
}

#: Table II ("Ours"): trained on one screw, tested on it and on four unseen screws.
PAPER_TABLE_II_DEG: dict[str, float] = {
    "screw_train": 3.7,
    "screw_test_1": 4.6,
    "screw_test_2": 5.3,
    "screw_test_3": 4.1,
    "screw_test_4": 5.6,
}
