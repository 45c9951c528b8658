"""`equitac bench closed-loop`: the paper's Tables III / IV in the MuJoCo envs (docs/closed_loop.md).

protocol (the run as data) -> policies / estimator (what each task trains) ->
runner (one episode: base policy at chunk rate, corrector at sensor rate) ->
benchmark (every cell on the same seeds) -> schema -> tables / plots; paper holds
the paper's figures; command is the CLI entry.
"""
