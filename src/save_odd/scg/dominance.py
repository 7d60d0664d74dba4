"""The warning for rows of a learned model that rest more on the prior than on the data."""

from __future__ import annotations

from typing import Any

__all__ = ["prior_dominated_warning"]


def prior_dominated_warning(scg: Any) -> str | None:
    """One plain line when rows of ``scg`` rest more on the prior than on the data, else None.

    Args:
        scg: An :class:`~save_odd.scg.AugmentedSCG`.

    Returns:
        The warning (how many situations, the first few names), or None.
    """
    from save_odd.scg.model import PRIOR_DOMINATED_SHOWN

    dominated = scg.prior_dominated
    if not dominated:
        return None
    first = ", ".join(dominated[:PRIOR_DOMINATED_SHOWN])
    more = ", ..." if len(dominated) > PRIOR_DOMINATED_SHOWN else ""
    est = scg.estimator
    support = f"--prior-support {est.support}" if est is not None else "the prior"
    return (
        f"warning: the prior outweighs the data in {len(dominated):,} of {scg.n_situations:,} "
        f"situations ({first}{more}): their pseudo-counts ({support}) exceed their observed "
        "transitions, so their rows are mostly the prior's"
    )
