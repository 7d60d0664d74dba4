"""Public names that load their module on first use (PEP 562), for light package imports."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, MutableMapping
from types import ModuleType
from typing import TYPE_CHECKING, Any

__all__ = ["issparse", "lazy_exports", "lazy_module", "pyplot", "scipy_sparse"]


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


class _LazyModule(ModuleType):
    """A module that imports its target on first attribute access, then becomes it."""

    def __getattr__(self, attr: str) -> Any:
        module = importlib.import_module(self.__name__)
        self.__dict__.update(module.__dict__)  # later lookups are plain dictionary reads
        return getattr(module, attr)


def lazy_module(name: str) -> ModuleType:
    """``name`` as a module object that imports it only when an attribute is first read.

    ``scipy.sparse`` costs about 0.1 s to import and a small dense model never needs it:
    :data:`scipy_sparse` is it, bound once here for every module.

    >>> lazy_module("math").sqrt(9.0)
    3.0
    """
    loaded = sys.modules.get(name)
    return loaded if loaded is not None else _LazyModule(name)


if TYPE_CHECKING:
    import scipy.sparse as scipy_sparse
else:
    scipy_sparse = lazy_module("scipy.sparse")
"""``scipy.sparse``, imported when first used: modules ``from save_odd.lazy import
scipy_sparse as sp`` (the type checker sees the module itself)."""


def issparse(value: object) -> bool:
    """Whether ``value`` is a scipy.sparse array or matrix, without importing scipy.sparse.

    Nothing can be sparse before scipy.sparse is imported, so until then the answer is False.
    """
    module = sys.modules.get("scipy.sparse")
    return module is not None and bool(module.issparse(value))


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, imported on first use (figures go to files).

    Modules that draw only on demand call this rather than import matplotlib at load time.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
