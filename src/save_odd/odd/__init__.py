"""ODDs and situations: attributes with discrete values, the Situation Coverage Grid.

The specification's pydantic models load on first use, so a model read without an ODD never
loads pydantic or YAML.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from save_odd.lazy import lazy_exports
from save_odd.odd.model import ODD, ClassifiedColumns
from save_odd.odd.situation import OutOfOdd, Situation, situation_name

if TYPE_CHECKING:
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

_LAZY = {
    name: "save_odd.odd.spec" for name in ("AttributeSpec", "BinsSpec", "OddSpec", "read_odd_spec")
}
"""Public name -> the module that defines it."""

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals(), __all__)
del lazy_exports  # the loader is no name of this package
