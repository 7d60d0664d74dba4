"""PCTL properties: syntax tree, parser (PRISM/Storm syntax) and state-formula evaluation.

The package's names are those of its three modules: each module's ``__all__`` is the list.
"""

from __future__ import annotations

from save_odd.pctl import ast, evaluate, parser
from save_odd.pctl.ast import *  # noqa: F403 - re-exported: ast.__all__ below
from save_odd.pctl.evaluate import *  # noqa: F403 - re-exported: evaluate.__all__ below
from save_odd.pctl.parser import *  # noqa: F403 - re-exported: parser.__all__ below

__all__: list[str] = []
__all__ += ast.__all__
__all__ += evaluate.__all__
__all__ += parser.__all__
