"""Public names that load their module on first use (PEP 562), for light package imports."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, names: Mapping[str, str], namespace: MutableMapping[str, Any], public: list[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose ``names`` load when first used.

    Args:
        package: The package's name, for the error of an unknown attribute.
        names: Public name -> the module that defines it.
        namespace: The package's ``globals()``; a loaded name is cached there.
        public: The package's ``__all__`` (what ``dir()`` lists).

    >>> getattr_, dir_ = lazy_exports("p", {"sqrt": "math"}, {}, ["sqrt"])
    >>> getattr_("sqrt")(4.0), dir_()
    (2.0, ['sqrt'])
    """

    def getattr_(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted(public)

    return getattr_, dir_
