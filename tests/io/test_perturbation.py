from __future__ import annotations

from typing import get_args

import pytest

from save_odd.driving import perturbations as driving
from save_odd.errors import ScenarioError
from save_odd.io.numbers import Limits
from save_odd.io.perturbation import perturbation_problem, read_perturbation_text
from save_odd.maritime import perturbations as maritime

RULES = {"faster": Limits(gt=1, le=2), "crowd": Limits(ge=1, le=9, integer=True)}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("faster", "expected NAME:FACTOR@TIME, e.g. faster:1.5@10"),
        ("faster:1.2.3@4", "factor and time must be numbers"),
        ("slower:1.5@0", "unknown name 'slower' (known: faster, crowd)"),
        ("crowd:2.5@0", "crowd: factor must be"),
        ("faster:1.5@-1", "faster: time must be"),
    ],
)
def test_bad_text_is_one_line_naming_it(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        read_perturbation_text(text, RULES, "faster:1.5@10")
    line = str(info.value)
    assert line.startswith(f"perturbation {text!r}: ") and message in line and "\n" not in line


def test_good_text_and_the_time_suffix() -> None:
    assert read_perturbation_text(" crowd : 3 @ 20s ", RULES, "x") == ("crowd", 3.0, 20.0)
    assert perturbation_problem("crowd", 3, 0, RULES) is None


@pytest.mark.parametrize("module", [maritime, driving])
def test_each_domain_lists_every_kind_it_declares(module: object) -> None:
    kinds = get_args(module.PerturbationKind)  # type: ignore[attr-defined]
    problem = module.perturbation_problem("nonsense", 1, 0)  # type: ignore[attr-defined]
    assert problem == f"unknown name 'nonsense' (known: {', '.join(kinds)})"
