"""Typed errors of the SDK.

Every error says what was wrong and what was expected. All derive from
`EquitacError`, so a caller can catch the whole family in one place, and each
also derives from the closest builtin (`ValueError`, `FileNotFoundError`, ...)
so generic handlers keep working.
"""
from __future__ import annotations


def value_repr(value: object, limit: int = 40) -> str:
    """repr(value) cut to `limit` characters, for error messages; never raises.

    A message must not fail to build: repr() of an int over 4300 digits raises ValueError, and a caller's
    object may have a broken __repr__.
    """
    try:
        text = repr(value)
    except Exception:  # the int digit limit, or a __repr__ that raises
        if isinstance(value, int):
            return f"<an int of about {value.bit_length() * 0.30103:.0f} digits>"
        return f"<a {type(value).__name__} whose repr() fails>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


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


class FormatTypeError(UnknownFormatError, TypeError):
    """A pose format or quaternion order is not a string (a list, None, ...): expected one of the format names."""


class ChunkIndexError(ChunkError, IndexError):
    """An action chunk step index is out of range, or a slice that selects no valid steps (step 0)."""


class ChunkIndexTypeError(ChunkIndexError, TypeError):
    """An action chunk index is neither an int nor a slice (a str, a float, a bool, a list, ...)."""


class ArgumentTypeError(InputError, TypeError):
    """An argument has the wrong type (e.g. `commit="no"` where True or False is expected)."""


class ClockError(InputError):
    """The corrector's clock returned a value it cannot use: not a number, NaN / Inf, or earlier than before.

    The clock must return finite monotonic seconds that never go back (time.monotonic does).
    """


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


# -- training a new object ------------------------------------------------------------
class CanonicalFrameError(InputError):
    """A canonical training frame cannot teach the estimator what the runtime will see: contact the runtime
    refuses as implausible, a duplicate of another frame, or (bundle) a frame its own corrector does not apply."""


class NoContactFrameError(CanonicalFrameError):
    """A canonical training frame has no contact by the runtime's rule (the reconstructor's contact mask below
    CorrectorConfig's min_contact_fraction): at run time the corrector would call it `no_contact`."""


class EstimatorAccuracyError(EquitacError, ValueError):
    """A trained estimator failed its accuracy check (its measured error exceeds the limit): it was not written."""
