from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@pytest.mark.parametrize(
    ("text", "left", "right", "bound", "complement"),
    [
        ('P=? [ F<=5 "a" ]', None, '"a"', 5, False),
        ('P=? [ F "a" | "b" ]', None, '"a" | "b"', None, False),
        ('P>=0.9 [ G<=3 !"a" ]', None, '"a"', 3, True),  # no double negation
        ('P=? [ G "a" & "b" ]', None, '!("a" & "b")', None, True),
        ('P=? [ "a" U<=2 "b" ]', '"a"', '"b"', 2, False),
        ('P=? [ true U "b" ]', "true", '"b"', None, False),  # an explicit left stays
    ],
)
def test_until_form(
    text: str, left: str | None, right: str, bound: int | None, complement: bool
) -> None:
    from save_odd.pctl.evaluate import UntilForm, until_form
    from save_odd.pctl.parser import parse_property

    expected_left = None if left is None else parse_state_formula(left)
    assert until_form(parse_property(text).path) == UntilForm(
        expected_left, parse_state_formula(right), bound, complement
    )


def test_next_has_no_until_form() -> None:
    from save_odd.pctl.evaluate import until_form
    from save_odd.pctl.parser import parse_property

    with pytest.raises(TypeError, match="no until form"):
        until_form(parse_property('P=? [ X "a" ]').path)


_ATOMS = ['"a"', '"b"', "true", "false"]


@st.composite
def _formulas(draw: st.DrawFn, depth: int = 3) -> str:
    if depth == 0 or draw(st.booleans()):
        return draw(st.sampled_from(_ATOMS))
    kind = draw(st.sampled_from(["!", "&", "|"]))
    if kind == "!":
        return f"!({draw(_formulas(depth - 1))})"
    return f"({draw(_formulas(depth - 1))}) {kind} ({draw(_formulas(depth - 1))})"


@settings(max_examples=100, deadline=None)
@given(
    phi=_formulas(),
    psi=_formulas(),
    kind=st.sampled_from(["F", "G", "U"]),
    bound=st.none() | st.integers(0, 9),
)
def test_until_masks_follow_the_path_semantics(
    phi: str, psi: str, kind: str, bound: int | None
) -> None:
    """``F φ``: φ1 true, φ2 φ; ``G φ``: φ2 the states outside φ, complemented; ``U`` as written."""
    from save_odd.pctl.evaluate import until_masks
    from save_odd.pctl.parser import parse_property

    labels = {"a": np.array([True, False, True, False]), "b": np.array([False, True, True, False])}

    class Model:
        n_states = 4

        def label(self, name: str) -> np.ndarray:
            return labels[name]

    b = "" if bound is None else f"<={bound}"
    path = {"F": f"F{b} {phi}", "G": f"G{b} {phi}", "U": f"({phi}) U{b} ({psi})"}[kind]
    left, right, steps, complement = until_masks(parse_property(f"P=? [ {path} ]"), Model())
    mask = state_mask(parse_state_formula(phi), labels)
    if kind == "U":
        expected = (mask, state_mask(parse_state_formula(psi), labels))
    else:
        expected = (np.ones(4, bool), ~mask if kind == "G" else mask)
    assert left.tolist() == expected[0].tolist() and right.tolist() == expected[1].tolist()
    assert (steps, complement) == (bound, kind == "G")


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
