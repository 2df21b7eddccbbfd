"""Student t quantiles without importing scipy.stats (whose import costs more than most stages).

``scipy.special.stdtrit`` is the inverse of Student's t distribution function, the same function
``scipy.stats.t.ppf`` evaluates.
"""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=512)
def t_quantile(p: float, dof: int) -> float:
    """The `p` quantile of Student's t with `dof` degrees of freedom."""
    from scipy.special import stdtrit

    return float(stdtrit(dof, p))
