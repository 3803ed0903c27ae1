"""Confidence bounds for campaign failure rates.

A campaign of N independent trials with k failures gives a binomial sample. The exact one-sided
Clopper–Pearson upper bound at confidence 1 - a is the p for which observing at most k failures has
probability a:

    P[Binomial(N, p) <= k] = a   <=>   p_upper = BetaInv(1 - a; k + 1, N - k)     (k < N),

and p_upper = 1 for k = N. With no failures, (1 - p)^N = a gives p_upper = 1 - a^(1/N) (the "rule
of three" p ~ 3/N for a = 0.05).
"""

from __future__ import annotations

import numbers


def clopper_pearson_upper(failures: int, trials: int, confidence: float = 0.95) -> float:
    """Exact one-sided Clopper–Pearson upper confidence bound on a failure probability.

    Args:
        failures: Observed failures k, 0 <= k <= trials.
        trials: Number of independent trials N >= 1.
        confidence: One-sided confidence level 1 - a, in (0, 1).

    Returns:
        The smallest p_upper such that P[p <= p_upper] >= confidence; 1.0 when every trial failed.

    Raises:
        ValueError: If the counts or the confidence level are out of range.
    """
    for name, value in (("failures", failures), ("trials", trials)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f"{name} = {value!r}: must be an integer")
    if trials < 1:
        raise ValueError(f"trials = {trials}: need at least one trial")
    if not 0 <= failures <= trials:
        raise ValueError(f"failures = {failures}: must be in [0, trials = {trials}]")
    if not (isinstance(confidence, numbers.Real) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence = {confidence!r}: must be a number in (0, 1), e.g. 0.95")
    if failures == trials:
        return 1.0
    from scipy.stats import beta

    # For k = 0 this equals the closed form 1 - (1 - c)^(1/N) (tested to 1e-15).

    return float(beta.ppf(confidence, failures + 1, trials - failures))
