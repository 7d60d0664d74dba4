from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import save_odd


def test_all_is_sorted_and_complete() -> None:
    assert len(set(save_odd.__all__)) == len(save_odd.__all__)  # order: ruff RUF022
    assert dir(save_odd) == sorted(save_odd.__all__)
    # nothing else public is defined at the top: only the typing helpers of the lazy loader
    stray = {
        n
        for n, v in vars(save_odd).items()
        if not n.startswith("_") and n not in save_odd.__all__ and not isinstance(v, type(save_odd))
    }
    assert stray <= {"annotations", "TYPE_CHECKING", "Any"}
    for name in save_odd.__all__:
        assert getattr(save_odd, name) is not None


def test_lazy_names_are_the_defining_modules_objects() -> None:
    from save_odd.analysis import synthesise
    from save_odd.engine import check
    from save_odd.scg import AugmentedSCG

    assert save_odd.check is check
    assert save_odd.synthesise is synthesise
    assert save_odd.AugmentedSCG is AugmentedSCG


def test_unknown_attribute_is_an_attribute_error() -> None:
    try:
        save_odd.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("expected AttributeError")


def test_import_is_light() -> None:
    """``import save_odd`` loads none of the heavy libraries (measured in benchmarks/startup.py)."""
    code = (
        "import sys, save_odd; "
        "print(','.join(m for m in ('numpy', 'scipy', 'pandas', 'matplotlib', 'pyarrow', "
        "'stormpy', 'pydantic') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_every_module_has_all_and_docstring() -> None:
    for info in pkgutil.walk_packages(save_odd.__path__, "save_odd."):
        module = importlib.import_module(info.name)
        assert module.__doc__, f"{info.name} has no docstring"
        if not info.name.endswith("__main__"):
            assert hasattr(module, "__all__"), f"{info.name} has no __all__"
