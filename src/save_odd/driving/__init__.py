"""The automated-driving case study on highway-env, behind the domain interface."""

from __future__ import annotations

__all__: list[str] = []
