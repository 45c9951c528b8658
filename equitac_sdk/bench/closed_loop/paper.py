"""The paper's manipulation figures (real robot, 20 episodes per cell), to print beside ours.

Table III rows: FM (RGB), FM (RGB w/T), EquiTac; columns task x condition.
Our "fm" stands in for FM (RGB) (it sees the scene state a camera tracker
gives), "fm_tactile" for FM (RGB w/T). Table IV: EquiTac with an RGB-input
vs a normal-map estimator, w/o and w/ perturbation (the paper's fourth column
is "Tea", the pouring task). Sample efficiency (Fig. 6): only the two figures
the text states are known (the plotted curve is not in the source).
"""
from __future__ import annotations

PAPER_TABLE_III = {
    "fm": {"draw": (1.00, 0.05, 0.00), "flower": (0.90, 0.00, 0.05), "straw": (0.45, 0.25, 0.40),
           "pour": (0.90, 0.45, 0.40)},
    "fm_tactile": {"draw": (0.95, 0.15, 0.00), "flower": (0.90, 0.05, 0.00), "straw": (0.90, 0.35, 0.50),
                   "pour": (1.00, 0.30, 0.35)},
    "equitac": {"draw": (1.00, 0.90, 0.95), "flower": (1.00, 0.85, 0.90), "straw": (0.90, 0.85, 0.90),
                "pour": (1.00, 0.95, 0.95)},
}
_CONDITION_INDEX = {"no_var": 0, "var_init": 1, "pert": 2}

#: method -> task -> (no_var, pert)
PAPER_TABLE_IV = {
    "equitac_rgb": {"draw": (1.00, 0.15), "flower": (0.95, 0.30), "straw": (0.80, 0.60), "pour": (1.00, 0.50)},
    "equitac": {"draw": (1.00, 0.95), "flower": (1.00, 0.80), "straw": (0.90, 0.90), "pour": (1.00, 0.95)},
}

#: what the paper's text says about Fig. 6 (Flower): EquiTac on 10 demos, the FM w/T baseline's best
PAPER_SAMPLE_EFFICIENCY = {"equitac_10_demos": 0.90, "fm_tactile_best_up_to_60_demos": 0.75}


def paper_table_iii(method: str, task: str, condition: str) -> float | None:
    """The paper's success rate of a Table III cell, None where it has none."""
    row = PAPER_TABLE_III.get(method, {}).get(task)
    index = _CONDITION_INDEX.get(condition)  # the slip conditions are not the paper's
    return None if row is None or index is None else row[index]


def paper_table_iv(method: str, task: str, condition: str) -> float | None:
    """The paper's Table IV cell (conditions no_var = w/o, pert = w/), None elsewhere."""
    row = PAPER_TABLE_IV.get(method, {}).get(task)
    index = {"no_var": 0, "pert": 1}.get(condition)
    return None if row is None or index is None else row[index]
