"""The two-rate loop: base policy at chunk rate, correct() at sensor rate, in two threads."""
from equitac_sdk.adapters.runner.configuration_runner import RunnerConfig
from equitac_sdk.adapters.runner.deadline_stats import DeadlineStats, DeadlineSummary
from equitac_sdk.adapters.runner.modeling_runner import RunReport, TwoRateRunner

__all__ = ["RunnerConfig", "TwoRateRunner", "RunReport", "DeadlineStats", "DeadlineSummary"]
