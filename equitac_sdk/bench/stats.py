"""Success-rate statistics shared by the benchmarks: Wilson score intervals of a closed-loop cell."""
from __future__ import annotations

import math

from equitac_sdk.errors import InputError

Z_95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a success rate k / n; both in [0, 1].

    Better than the normal approximation at the small n and the rates near 0
    or 1 this benchmark produces (20 episodes, 0.00 or 1.00 are common).
    """
    if n < 1 or not 0 <= successes <= n:
        raise InputError(f"{successes} successes out of {n}; expected n >= 1 and 0 <= successes <= n")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    # k = 0 and k = n have exact ends 0 and 1; rounding would otherwise leave ~1e-17 off the rate
    low = 0.0 if successes == 0 else min(max(0.0, centre - half), p)
    high = 1.0 if successes == n else max(min(1.0, centre + half), p)
    return low, high
