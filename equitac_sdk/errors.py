"""Typed errors of the SDK.

Every error says what was wrong and what was expected. All derive from
`EquitacError`, so a caller can catch the whole family in one place, and each
also derives from the closest builtin (`ValueError`, `FileNotFoundError`, ...)
so generic handlers keep working.
"""
from __future__ import annotations


class EquitacError(Exception):
    """Base class of every error raised by equitac_sdk."""


# -- input data -----------------------------------------------------------------
class InputError(EquitacError, ValueError):
    """An input array or value is malformed."""


class FrameShapeError(InputError):
    """A tactile frame has the wrong size or channel count."""


class FrameDtypeError(InputError, TypeError):
    """A tactile frame has the wrong dtype."""


class NonFiniteError(InputError):
    """NaN or Inf where finite numbers are required."""


class RotationError(InputError):
    """A rotation matrix is not orthonormal with det +1."""


class ChunkError(InputError):
    """An action chunk is empty or malformed."""


class UnknownFormatError(InputError):
    """A pose/action format name is not one of the supported ones."""


# -- configuration and models -----------------------------------------------------
class ConfigError(EquitacError, ValueError):
    """A configuration value is invalid or inconsistent."""


class ModelFileError(EquitacError, ValueError):
    """A model file (ONNX, bundle) is missing, corrupted or does not match."""


class ModelMetadataError(ModelFileError):
    """A model file's metadata is missing, of another version, or mismatched."""


class BackgroundMissingError(EquitacError, ValueError):
    """A background (no-contact) frame is required but was not given."""


class BackgroundMismatchError(EquitacError, ValueError):
    """The no-contact frame in use does not look like the calibration sensor's (another sensor or lighting)."""


class CalibrationError(EquitacError, ValueError):
    """Calibration data cannot be used (too few presses, failed fits, ...)."""


# -- kinematics ---------------------------------------------------------------------
class KinematicsError(EquitacError, ValueError):
    """Kinematic model problems (bad URDF, unknown frame, wrong joint count)."""


class JointLimitError(KinematicsError):
    """A joint configuration lies outside the model's limits."""


class IKError(KinematicsError):
    """Inverse kinematics did not converge to the requested tolerance."""


# -- runtime ------------------------------------------------------------------------
class SensorError(EquitacError, RuntimeError):
    """A sensor disconnected, stalled or delivered an unusable frame."""


class ConcurrencyError(EquitacError, RuntimeError):
    """Corrector state was changed by another call between computing and committing a result."""


class ColourOrderError(InputError):
    """A tactile frame's colour order (RGB vs BGR) does not match the calibration background."""


class MissingDependencyError(EquitacError, ImportError):
    """An optional dependency (extra) is needed for this call."""
