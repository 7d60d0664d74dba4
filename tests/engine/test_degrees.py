from __future__ import annotations

import numpy as np
import pytest

from save_odd.engine import aggregate, normalised_degrees, violation_degrees


def test_paper_success_bound() -> None:
    d, v = violation_degrees(np.array([[0.85], [0.94], [0.96], [0.99]]), [">="], [0.96])
    assert d[:, 0] == pytest.approx([0.11, 0.02, 0.0, 0.0])
    assert v[:, 0].tolist() == [True, True, False, False]


@pytest.mark.parametrize(
    ("op", "value", "violated", "degree"),
    [
        ("<", 0.5, True, 0.0),  # on a strict bound: violated, degree 0
        ("<", 0.6, True, 0.1),
        ("<", 0.4, False, 0.0),
        ("<=", 0.5, False, 0.0),
        ("<=", 0.7, True, 0.2),
        (">", 0.5, True, 0.0),
        (">", 0.3, True, 0.2),
        (">", 0.9, False, 0.0),
        (">=", 0.5, False, 0.0),
        (">=", 0.2, True, 0.3),
    ],
)
def test_each_operator(op: str, value: float, violated: bool, degree: float) -> None:
    d, v = violation_degrees(np.array([[value]]), [op], [0.5])
    assert bool(v[0, 0]) is violated
    assert d[0, 0] == pytest.approx(degree)


def test_queries_without_bound_never_violate() -> None:
    d, v = violation_degrees(np.array([[1.0, 0.7]]), [None, "<"], [None, 0.5])
    assert v.tolist() == [[False, True]]
    assert d[0].tolist() == pytest.approx([0.0, 0.2])


def test_aggregations() -> None:
    degrees = np.array([[0.005, 0.1], [0.0, 0.0], [0.01, 0.0]])
    ops, bounds = ["<", ">="], [0.99, 0.5]
    assert aggregate(degrees).tolist() == [0.1, 0.0, 0.01]
    assert aggregate(degrees, "sum") == pytest.approx([0.105, 0.0, 0.01])
    assert aggregate(degrees, "normalised", ops=ops, bounds=bounds) == pytest.approx(
        [0.5, 0.0, 1.0]
    )
    with pytest.raises(ValueError, match="needs"):
        aggregate(degrees, "normalised")
    with pytest.raises(ValueError, match="unknown aggregation"):
        aggregate(degrees, "mean")  # type: ignore[arg-type]
    assert aggregate(np.zeros((3, 0))).tolist() == [0.0, 0.0, 0.0]


def test_normalised_without_room_is_zero() -> None:
    d, v = violation_degrees(np.array([[1.0, 0.0]]), ["<", ">"], [1.0, 0.0])
    assert v.tolist() == [[True, True]]
    assert normalised_degrees(d, ["<", ">"], [1.0, 0.0]).tolist() == [[0.0, 0.0]]


def test_shape_checks() -> None:
    with pytest.raises(ValueError, match="columns"):
        violation_degrees(np.zeros((2, 3)), ["<"], [0.5])
    with pytest.raises(ValueError, match="operators"):
        violation_degrees(np.zeros((2, 1)), ["<"], [0.5, 0.2])
    with pytest.raises(ValueError, match="unknown bound operator"):
        violation_degrees(np.zeros((2, 1)), ["=="], [0.5])
