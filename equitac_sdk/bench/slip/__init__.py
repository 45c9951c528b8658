"""`equitac bench slip`: the object's translation on the pad, open loop, in simulation (docs/slip.md).

protocol (the run as data) -> runner (render, reconstruct, estimate yaw and shift per frame) ->
schema (the versioned JSON) -> tables; command is the CLI entry.
"""
