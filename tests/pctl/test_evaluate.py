from __future__ import annotations

import numpy as np
import pytest

from save_odd.errors import UnknownLabelError
from save_odd.pctl import parse_state_formula, state_mask
from save_odd.scg import AugmentedSCG


@pytest.fixture
def scg() -> AugmentedSCG:
    P = np.eye(4)
    return AugmentedSCG.from_matrix(
        P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"], labels={"ttc=short": ["s2"]}
    )


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('"f1"', [0, 0, 1, 0]),
        ('"s1"', [1, 0, 0, 0]),
        ('"ttc=short"', [0, 1, 0, 0]),
        ('!"f1" & !"f2"', [1, 1, 0, 0]),
        ('"f1" | "s2"', [0, 1, 1, 0]),
        ("true", [1, 1, 1, 1]),
        ("false", [0, 0, 0, 0]),
        ('"out_of_odd"', [0, 0, 0, 0]),
        ('!("s1" | "failure")', [0, 1, 0, 0]),
    ],
)
def test_masks(scg: AugmentedSCG, text: str, expected: list[int]) -> None:
    assert state_mask(parse_state_formula(text), scg).tolist() == [bool(x) for x in expected]


def test_mask_is_a_copy(scg: AugmentedSCG) -> None:
    mask = state_mask(parse_state_formula('"f1"'), scg)
    mask[:] = True
    assert scg.label("f1").sum() == 1


def test_unknown_label_is_named_with_known_ones(scg: AugmentedSCG) -> None:
    with pytest.raises(UnknownLabelError, match="'f3'") as info:
        state_mask(parse_state_formula('"f3" | "f1"'), scg)
    assert "f1" in str(info.value) and "ttc=short" in str(info.value)


def test_mapping_source() -> None:
    labels = {"a": np.array([True, False]), "b": np.array([False, False])}
    assert state_mask(parse_state_formula('"a" | "b"'), labels).tolist() == [True, False]
    assert state_mask(parse_state_formula("true"), labels).tolist() == [True, True]
    with pytest.raises(UnknownLabelError, match="known labels: a, b"):
        state_mask(parse_state_formula('"c"'), labels)


def test_until_masks_forms() -> None:
    import numpy as np
    import pytest

    from save_odd.pctl.evaluate import until_masks
    from save_odd.pctl.parser import parse_property

    labels = {"a": np.array([True, False, True]), "b": np.array([False, True, False])}

    class Model:
        n_states = 3

        def label(self, name: str) -> np.ndarray:
            return labels[name]

    left, right, steps, comp = until_masks(parse_property('P=? [ "a" U<=4 "b" ]'), Model())
    assert left.tolist() == [True, False, True] and right.tolist() == [False, True, False]
    assert (steps, comp) == (4, False)
    left, right, steps, comp = until_masks(parse_property('P=? [ G "a" ]'), Model())
    assert left.all() and right.tolist() == [False, True, False] and (steps, comp) == (None, True)
    with pytest.raises(TypeError):
        until_masks(parse_property('P=? [ X "a" ]'), Model())


def test_long_chains_and_deep_negations_evaluate_without_recursion() -> None:
    from save_odd.pctl.ast import Not

    labels = {f"s{i}": np.eye(5, dtype=bool)[i] for i in range(5)}
    any_of = parse_state_formula(" | ".join(f'"s{i % 4}"' for i in range(50_000)))
    assert state_mask(any_of, labels).tolist() == [True, True, True, True, False]
    all_of = parse_state_formula(" & ".join(['!"s4"'] * 50_000))
    assert state_mask(all_of, labels).tolist() == [True, True, True, True, False]
    formula = parse_state_formula('"s0"')
    for _ in range(50_001):  # built in code: no parser limit applies
        formula = Not(formula)
    assert state_mask(formula, labels).tolist() == [False, True, True, True, True]
