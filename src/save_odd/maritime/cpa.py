"""Closest point of approach (CPA/TCPA) and time to collision, vectorised over any shape."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from save_odd.errors import OptionError

__all__ = ["cpa", "time_to_collision"]

FloatArray = NDArray[np.float64]


def _pair(r: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
    ra = np.asarray(r, dtype=np.float64)
    va = np.asarray(v, dtype=np.float64)
    if ra.shape[-1:] != (2,) or va.shape[-1:] != (2,):
        raise OptionError(f"r and v need a last axis of length 2, got {ra.shape} and {va.shape}")
    return ra, va


def cpa(r: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Time and distance of the closest point of approach of two vessels on straight courses.

    ``r`` and ``v`` broadcast against each other over every axis but the last.

    Args:
        r: Relative position ``p_target - p_own``, shape ``(..., 2)``, metres.
        v: Relative velocity ``v_target - v_own``, shape ``(..., 2)``, m/s.

    Returns:
        ``(tcpa, dcpa)``: TCPA ``-(r·v)/|v|²`` in seconds (negative when the vessels diverge,
        0 when the relative velocity is zero) and DCPA ``|r + v·tcpa|`` in metres (``|r|``
        when the relative velocity is zero).

    Examples:
        >>> tcpa, dcpa = cpa([100.0, 50.0], [-10.0, 0.0])
        >>> float(tcpa), float(dcpa)
        (10.0, 50.0)
    """
    ra, va = _pair(r, v)
    vv = np.einsum("...i,...i->...", va, va)
    rv = np.einsum("...i,...i->...", ra, va)
    moving = vv > 0.0
    tcpa = np.where(moving, -rv / np.where(moving, vv, 1.0), 0.0)
    closest = ra + va * tcpa[..., None]
    dcpa = np.sqrt(np.einsum("...i,...i->...", closest, closest))
    return tcpa, dcpa


def time_to_collision(r: ArrayLike, v: ArrayLike, collision_distance: ArrayLike) -> FloatArray:
    """First time ``t >= 0`` at which ``|r + v·t| < collision_distance``.

    Solves ``|v|² t² + 2 (r·v) t + |r|² - d² = 0`` for its smaller root.

    Args:
        r: Relative position ``p_target - p_own``, shape ``(..., 2)``, metres.
        v: Relative velocity ``v_target - v_own``, shape ``(..., 2)``, m/s.
        collision_distance: Separation counted as collision, metres (broadcasts with ``r[..., 0]``).

    Returns:
        Seconds until the separation first falls below ``collision_distance``: 0 when it already
        is, ``+inf`` when it never will on the current courses.

    Examples:
        >>> float(time_to_collision([100.0, 0.0], [-10.0, 0.0], 20.0))
        8.0
        >>> float(time_to_collision([100.0, 0.0], [10.0, 0.0], 20.0))
        inf
    """
    ra, va = _pair(r, v)
    d = np.asarray(collision_distance, dtype=np.float64)
    vv = np.einsum("...i,...i->...", va, va)
    rv = np.einsum("...i,...i->...", ra, va)
    c = np.einsum("...i,...i->...", ra, ra) - d * d
    disc = rv * rv - vv * c
    approaching = (vv > 0.0) & (disc > 0.0) & (rv < 0.0)
    safe_vv = np.where(approaching, vv, 1.0)
    root = (-rv - np.sqrt(np.where(approaching, disc, 0.0))) / safe_vv
    ttc = np.where(approaching, np.maximum(root, 0.0), np.inf)
    result: FloatArray = np.where(c < 0.0, 0.0, ttc)
    return result
