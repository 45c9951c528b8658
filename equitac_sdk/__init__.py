"""equitac-sdk: tactile-equivariant residual rotation correction (EquiTac).

The stable surface is what this module exports; everything else is internal
and may change. Importing it never imports torch or escnn.
"""
from equitac_sdk.chunk import POSE_FORMATS, ActionChunk
from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.correction.corrector import CorrectionResult, CorrectionStatus, TactileCorrector
from equitac_sdk.correction.protocols import NormalReconstructor, ResidualPolicy, YawEstimate, YawEstimator
from equitac_sdk.tactile import NormalMap, TactileFrame
from equitac_sdk import errors

__version__ = "0.2.0"  # the release; pyproject reads it, CHANGELOG.md has its entry

__all__ = [
    "ActionChunk",
    "POSE_FORMATS",
    "CorrectorConfig",
    "CorrectionResult",
    "CorrectionStatus",
    "TactileCorrector",
    "NormalReconstructor",
    "YawEstimator",
    "ResidualPolicy",
    "YawEstimate",
    "NormalMap",
    "TactileFrame",
    "errors",
    "__version__",
]
