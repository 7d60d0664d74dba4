"""ODDs and situations: attributes with discrete values, the Situation Coverage Grid."""

from __future__ import annotations

from save_odd.odd.model import ODD, ClassifiedColumns
from save_odd.odd.situation import OutOfOdd, Situation, situation_name
from save_odd.odd.spec import AttributeSpec, BinsSpec, OddSpec, read_odd_spec

__all__ = [
    "ODD",
    "AttributeSpec",
    "BinsSpec",
    "ClassifiedColumns",
    "OddSpec",
    "OutOfOdd",
    "Situation",
    "read_odd_spec",
    "situation_name",
]
