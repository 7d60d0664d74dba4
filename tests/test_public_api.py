from __future__ import annotations
import __future__

import importlib
import pkgutil

import save_odd


def test_all_is_sorted_and_complete() -> None:
    public = {
        n
        for n, v in vars(save_odd).items()
        if not n.startswith("_") and not isinstance(v, type(save_odd) | __future__._Feature)
    }
    assert len(set(save_odd.__all__)) == len(save_odd.__all__)  # order: ruff RUF022
    assert set(save_odd.__all__) - {"__version__"} == public


def test_every_module_has_all_and_docstring() -> None:
    for info in pkgutil.walk_packages(save_odd.__path__, "save_odd."):
        module = importlib.import_module(info.name)
        assert module.__doc__, f"{info.name} has no docstring"
        if not info.name.endswith("__main__"):
            assert hasattr(module, "__all__"), f"{info.name} has no __all__"
