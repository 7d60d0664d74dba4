"""Every default of SAVE's commands, once: what a run uses when nobody says otherwise."""

from __future__ import annotations

__all__ = ["MAX_STEPS"]

MAX_STEPS = 100_000
"""Most steps per episode (``horizon_s / time_step_s``) unless a domain's scenario says less."""
