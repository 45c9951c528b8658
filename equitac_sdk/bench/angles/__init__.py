"""`equitac bench angles` / `bench estimator`: the paper's Tables I and II in simulation (docs/angle_tables.md).

protocol (the run as data) -> data (frames per object) -> runner (train, export,
evaluate each variant) -> schema (the versioned JSON) -> tables / plots; paper
holds the paper's figures; command is the CLI entry.
"""
