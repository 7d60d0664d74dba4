"""Possible one-step situation changes from the ODD spec, against a brute-force count."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import ODD, OddSpecError
from save_odd.errors import LimitError
from save_odd.odd.spec import OddSpec
from save_odd.odd.support import possible_transitions


def _brute_force(odd: ODD) -> np.ndarray:
    """Every pair of situations, each attribute's change checked and the changes counted."""
    attrs = odd.attributes
    k = odd.spec.max_changes or len(attrs)
    sits = odd.situations
    out = np.zeros((len(sits), len(sits)), dtype=bool)
    for a, b in itertools.product(range(len(sits)), repeat=2):
        changes = 0
        ok = True
        for spec, x, y in zip(attrs, sits[a].values, sits[b].values, strict=True):
            if x == y:
                continue
            changes += 1
            i, j = spec.values.index(x), spec.values.index(y)
            if spec.transitions is not None:
                ok &= (x, y) in spec.transitions
            elif spec.ordered:
                ok &= abs(i - j) == 1
        out[a, b] = ok and changes <= k
    return out


@st.composite
def odds(draw: st.DrawFn) -> ODD:
    n_attrs = draw(st.integers(1, 3))
    attributes = []
    for a in range(n_attrs):
        values = [f"v{i}" for i in range(draw(st.integers(1, 4)))]
        attr: dict[str, object] = {"name": f"a{a}", "values": values}
        kind = draw(st.sampled_from(["any", "ordered", "listed"]))
        if kind == "ordered":
            attr["ordered"] = True
        elif kind == "listed" and len(values) > 1:
            pairs = [[x, y] for x in values for y in values if x != y]
            attr["transitions"] = draw(st.lists(st.sampled_from(pairs), unique_by=str))
        attributes.append(attr)
    spec: dict[str, object] = {"name": "t", "attributes": attributes}
    if draw(st.booleans()):
        spec["max_changes"] = draw(st.integers(1, n_attrs))
    two_values = n_attrs > 1 and len(attributes[0]["values"]) > 1  # type: ignore[arg-type]
    if two_values and draw(st.booleans()):
        spec["exclude"] = [{"a0": "v0", "a1": "v0"}]
    return ODD.from_dict(spec)


@settings(max_examples=80, deadline=None)
@given(odds())
def test_possible_transitions_match_brute_force(odd: ODD) -> None:
    P = odd.possible_transitions()
    assert P.dtype == bool and P.shape == (len(odd.situations),) * 2
    np.testing.assert_array_equal(P.toarray(), _brute_force(odd))
    assert P.diagonal().all()  # staying is always possible


def test_maritime_with_ordered_densities() -> None:
    odd = ODD.from_dict(
        {
            "name": "m",
            "attributes": [
                {"name": "density_a", "values": ["none", "low", "high"], "ordered": True},
                {"name": "density_b", "values": ["none", "low", "high"], "ordered": True},
                {"name": "ttc", "values": ["short", "long"]},
            ],
            "exclude": [{"density_a": "none", "density_b": "none", "ttc": "short"}],
            "max_changes": 1,
        }
    )
    P = odd.possible_transitions()
    first = odd.situation("density_a=none,density_b=none,ttc=long").index
    successors = {odd.situations[j].name for j in P[[first]].indices}
    assert successors == {
        "density_a=none,density_b=none,ttc=long",
        "density_a=low,density_b=none,ttc=long",
        "density_a=none,density_b=low,ttc=long",
    }


def test_a_large_grid_is_built_from_its_transitions_only() -> None:
    """6 attributes of 7 values: 117,649 situations, 13 successors each with one change."""
    attrs = [
        {"name": f"a{i}", "values": [str(v) for v in range(7)], "ordered": True} for i in range(6)
    ]
    spec = OddSpec.model_validate({"name": "big", "attributes": attrs, "max_changes": 1})
    P = possible_transitions(spec)
    assert P.shape == (7**6, 7**6)
    assert P.nnz == 7**6 + 6 * 2 * 6 * 7**5  # stay, plus each attribute's 12 neighbour pairs
    assert P[[0]].indices.tolist() == [0, 1, 7, 49, 343, 2401, 16807]


def test_a_pattern_too_big_for_the_memory_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    import save_odd.io.memory as memory

    monkeypatch.setattr(memory, "available_memory", lambda: 5_000)
    attrs = [{"name": f"a{i}", "values": ["x", "y", "z"]} for i in range(3)]
    spec = OddSpec.model_validate({"name": "w", "attributes": attrs})
    with pytest.raises(LimitError, match=r"possible transitions of ODD 'w' \(729 pairs"):
        possible_transitions(spec)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"ordered": "yes"}, r"attributes\[0\]\.ordered: .*must be true or false, got 'yes'"),
        ({"transitions": [["none", "lots"]]}, r"attributes\[0\].*'lots' is not one of"),
        ({"transitions": [["none", "none"]]}, r"attributes\[0\].*is no change"),
        ({"transitions": [["none", "low"], ["none", "low"]]}, r"attributes\[0\].*listed twice"),
        ({"transitions": [["none"]]}, r"attributes\[0\]\.transitions\[0\]"),
        ({"ordered": True, "transitions": [["none", "low"]]}, r"either ordered or transitions"),
    ],
)
def test_bad_attribute_fields_are_one_line_errors(change: dict[str, object], match: str) -> None:
    attr = {"name": "a", "values": ["none", "low", "high"], **change}
    with pytest.raises(OddSpecError, match=match) as info:
        ODD.from_dict({"name": "t", "attributes": [attr]})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (0, r"max_changes.*greater than or equal to 1"),
        (3, r"max_changes 3 is more than the 2 attributes"),
        (1.5, r"max_changes: .*must be a whole number of attributes, got 1.5$"),
        ("one", r"max_changes: .*must be a whole number of attributes, got 'one'$"),
        (True, r"max_changes: .*got True$"),
    ],
)
def test_bad_max_changes_is_a_one_line_error(value: object, match: str) -> None:
    attrs = [{"name": "a", "values": ["x", "y"]}, {"name": "b", "values": ["x", "y"]}]
    with pytest.raises(OddSpecError, match=match) as info:
        ODD.from_dict({"name": "t", "attributes": attrs, "max_changes": value})
    assert "\n" not in str(info.value)


def test_yaml_fields_name_their_line() -> None:
    text = "name: t\nattributes:\n  - name: a\n    values: [x, y]\n    ordered: maybe\n"
    with pytest.raises(OddSpecError, match=r"line 5, attributes\[0\]\.ordered"):
        ODD.from_yaml_string(text, source="odd.yaml")


def test_numeric_values_in_transitions_and_round_trip() -> None:
    odd = ODD.from_yaml_string(
        "name: t\nattributes:\n  - name: a\n    values: [1, 2, 3]\n"
        "    transitions: [[1, 2], [2, 3]]\nmax_changes: 1\n"
    )
    assert odd.attributes[0].transitions == (("1", "2"), ("2", "3"))
    again = ODD.from_dict(odd.to_dict())
    assert again.spec == odd.spec
    plain = ODD.from_dict({"name": "p", "attributes": [{"name": "a", "values": ["x"]}]})
    assert "ordered" not in plain.to_dict()["attributes"][0]  # unchanged for existing ODDs
