"""A grid model's states are computed from its ODD's grid and behave as the tuples they replace."""

from __future__ import annotations

import json
import pickle
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from save_odd import ODD, AugmentedSCG, UnknownStateError
from save_odd.analysis import synthesise
from save_odd.engine import check
from save_odd.errors import ModelError
from save_odd.odd.grid import SituationGrid
from save_odd.scg.npz import FROM_ODD, read_npz
from save_odd.scg.states import GridStates, StateIndex, Which, on_grid, positions, repeated


@st.composite
def grids(draw: st.DrawFn) -> SituationGrid:
    """A small grid of 1-3 attributes of 1-4 values, with up to 3 exclusions (not all)."""
    attrs = tuple(f"a{i}" for i in range(draw(st.integers(1, 3))))
    values = tuple(tuple(f"v{j}" for j in range(draw(st.integers(1, 4)))) for _ in attrs)
    exclude = []
    for _ in range(draw(st.integers(0, 3))):
        picked = draw(st.lists(st.integers(0, len(attrs) - 1), min_size=1, max_size=2))
        exclude.append({attrs[k]: draw(st.sampled_from(values[k])) for k in picked})
    grid = SituationGrid(attrs, values, exclude)
    if not len(grid):
        reject()
    return grid


TAILS = st.lists(st.sampled_from(["f1", "f2", "s1", "a0=v0", "x"]), max_size=3).map(tuple)


@given(grids(), st.sampled_from(["id", "name"]), TAILS, st.data())
@settings(max_examples=120, deadline=None)
def test_grid_states_behave_as_the_tuple(
    grid: SituationGrid, which: Which, tail: tuple[str, ...], data: st.DataObject
) -> None:
    head = tuple(grid.ids() if which == "id" else grid.names())
    explicit = head + tail
    lazy = GridStates(grid, which) + tail
    assert isinstance(lazy, GridStates)
    assert len(lazy) == len(explicit) and list(lazy) == list(explicit)
    assert tuple(reversed(lazy)) == tuple(reversed(explicit))
    assert lazy == explicit and explicit == lazy and (lazy != explicit) is False
    assert hash(lazy) == hash(explicit) and lazy == GridStates(grid, which, tail)
    assert lazy != list(explicit) and lazy != (*explicit[:-1], "other")
    for i in range(-len(explicit), len(explicit)):
        assert lazy[i] == explicit[i] and lazy[np.int64(i)] == explicit[i]
    for bad in (len(explicit), -len(explicit) - 1):
        with pytest.raises(IndexError, match="tuple index out of range"):
            lazy[bad]
    with pytest.raises(TypeError):
        lazy["s1"]  # type: ignore[call-overload]
    start, stop = data.draw(st.integers(-6, 8)), data.draw(st.integers(-6, 8))
    step = data.draw(st.sampled_from([None, 1, 2, -1, -3]))
    assert lazy[start:stop:step] == explicit[start:stop:step]
    assert type(lazy[start:stop]) is tuple
    probes = {*explicit, "s0", "s01", f"s{len(head) + 1}", "a0=v9", "a0=v0,zz=v0", "", "f3"}
    for key in probes:
        assert (key in lazy) == (key in explicit)
        assert lazy.count(key) == explicit.count(key)
        for lo, hi in ((0, len(explicit)), (start, stop)):
            try:
                expected = explicit.index(key, lo, hi)
            except ValueError:
                with pytest.raises(ValueError, match="not in tuple"):
                    lazy.index(key, lo, hi)
            else:
                assert lazy.index(key, lo, hi) == expected
    assert 3 not in lazy and lazy.count(3) == 0
    assert lazy + ("y",) == (*explicit, "y")  # noqa: RUF005  # the + is what is tested
    assert ("y",) + lazy == ("y", *explicit)  # noqa: RUF005
    assert repeated(lazy) == sorted({s for s in explicit if explicit.count(s) > 1})
    back = pickle.loads(pickle.dumps(lazy))
    assert isinstance(back, GridStates) and back == explicit and back.which == which


@given(grids(), st.sampled_from(["id", "name"]))
@settings(max_examples=40, deadline=None)
def test_on_grid_turns_the_grids_own_list_lazy_and_keeps_others(
    grid: SituationGrid, which: Which
) -> None:
    listed = grid.ids() if which == "id" else grid.names()
    lazy = on_grid(listed, grid, which)
    assert isinstance(lazy, GridStates) and lazy == tuple(listed)
    assert dict(positions(lazy)) == {s: i for i, s in enumerate(listed)} == positions(listed)
    other = on_grid([*listed[:-1], "other"], grid, which)
    assert type(other) is tuple and other[-1] == "other"
    assert type(on_grid(listed, None, which)) is tuple


ODD_DATA = {
    "name": "t",
    "attributes": [
        {"name": "a", "values": ["x", "y", "z"]},
        {"name": "b", "values": ["u", "v"]},
    ],
    "exclude": [{"a": "x", "b": "u"}],
    "failures": {"f1": "", "f2": ""},
}


def grid_model(odd: ODD, *, lazy: bool) -> AugmentedSCG:
    """A counted model on the ODD's grid: with the ODD (lazy states) or as plain tuples."""
    n = odd.n_situations + len(odd.failures)
    rng = np.random.default_rng(3)
    counts = rng.integers(0, 4, size=(n, n)).astype(float)
    counts[odd.n_situations :] = 0.0
    return AugmentedSCG.from_counts(
        counts,
        situations=odd.situation_ids(),
        failures=odd.failures,
        names=odd.situation_names(),
        labels={"near": ["s2", "f1"]},
        odd=odd if lazy else None,
    )


def test_a_grid_model_is_lazy_and_answers_as_the_explicit_one() -> None:
    odd = ODD.from_dict(ODD_DATA)
    lazy, explicit = grid_model(odd, lazy=True), grid_model(odd, lazy=False)
    assert isinstance(lazy.situations, GridStates) and isinstance(lazy.names, GridStates)
    assert isinstance(lazy.states, GridStates) and isinstance(lazy._index, StateIndex)
    assert type(explicit.situations) is tuple and type(explicit.states) is tuple
    assert lazy.situations == explicit.situations and lazy.names == explicit.names
    assert lazy.states == explicit.states and tuple(lazy.states) == explicit.states
    for key in (*explicit.states, *explicit.names):
        assert lazy.index(key) == explicit.index(key)
    for key in explicit.states:
        assert np.array_equal(lazy.label(key), explicit.label(key))
    assert dict(lazy._index) == explicit._index and len(lazy._index) == len(explicit._index)
    assert np.array_equal(lazy.label("near"), explicit.label("near"))
    assert set(lazy.labels) >= set(explicit.labels) and lazy.label("a=y").sum() == 2
    for model in (lazy, explicit):
        with pytest.raises(UnknownStateError, match=r"'nope' is not a state .*s1, s2.*'f1', 'f2'"):
            model.index("nope")
    sunk = lazy.with_sinks(["s4"]).observe("a=x,b=v", "f2", 2.0)
    assert sunk.sinks == ("s4",) and isinstance(sunk.states, GridStates)
    assert sunk.index("a=z,b=u") == 3 and sunk.label("sink")[3]


def test_a_check_of_a_grid_model_keeps_its_lazy_ids_and_names() -> None:
    odd = ODD.from_dict(ODD_DATA)
    lazy, explicit = grid_model(odd, lazy=True), grid_model(odd, lazy=False)
    props = ['P<0.5 [ F<=2 "f1" ]', 'P>=0.1 [ X "near" ]']
    got, want = check(lazy, props), check(explicit, props)
    assert isinstance(got.situations, GridStates) and isinstance(got.names, GridStates)
    assert got.situations == want.situations and got.names == want.names
    assert json.loads(json.dumps(got.to_dict()))["situations"] == want.to_dict()["situations"]
    assert got.value("s3", 1) == want.value("s3", 1) and got.ranking() == want.ranking()
    synthesised = synthesise(lazy, props, max_sinks=2)
    assert synthesised.sinks == synthesise(explicit, props, max_sinks=2).sinks
    assert isinstance(synthesised.final.situations, GridStates)


def test_explicit_tuples_stay_tuples_and_errors_still_name_the_state() -> None:
    scg = AugmentedSCG.from_matrix(np.eye(3), states=["s1", "s2", "f1"], failures=["f1"])
    assert type(scg.situations) is tuple and type(scg.states) is tuple and type(scg._index) is dict
    odd = ODD.from_dict(ODD_DATA)
    n = odd.n_situations
    with pytest.raises(ModelError, match=r"repeated: \['s2'\]"):
        AugmentedSCG(
            situations=GridStates(odd.grid), failures=("s2",), matrix=np.eye(n + 1), odd=odd
        )


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_saved_and_loaded_a_grid_model_stays_lazy(tmp_path: Path, suffix: str) -> None:
    odd = ODD.from_dict(ODD_DATA)
    lazy = grid_model(odd, lazy=True)
    path = tmp_path / f"m{suffix}"
    lazy.save(path)
    back = AugmentedSCG.load(path)
    assert isinstance(back.situations, GridStates) and isinstance(back.names, GridStates)
    assert back.states == grid_model(odd, lazy=False).states and back.names == lazy.names
    assert np.array_equal(back.dense_matrix(), lazy.dense_matrix())
    if suffix == ".npz":  # the ids and names are not listed in the file
        with read_npz(path) as f:
            assert f.header["situations"] == FROM_ODD and f.header["names"] == FROM_ODD


def test_a_pickled_or_replaced_grid_model_is_still_lazy() -> None:
    lazy = grid_model(ODD.from_dict(ODD_DATA), lazy=True)
    back = pickle.loads(pickle.dumps(lazy))
    assert isinstance(back.states, GridStates) and back.states == lazy.states
    assert back.situations.grid is back.odd.grid  # type: ignore[attr-defined, union-attr]
    assert back.index("a=z,b=v") == lazy.index("a=z,b=v") == 4
    copied = replace(lazy, out_of_odd_rows=3)
    assert isinstance(copied.situations, GridStates) and copied.states == lazy.states


def test_a_million_situation_model_holds_no_million_strings() -> None:
    attrs = [{"name": f"a{i}", "values": [f"v{j}" for j in range(10)]} for i in range(6)]
    odd = ODD.from_dict({"name": "m", "attributes": attrs, "failures": {"f1": "", "f2": ""}})
    n = odd.n_situations + 2
    matrix = sp.csr_array(sp.identity(n, format="csr"))  # every state absorbing
    odd.grid  # noqa: B018  # the ODD's grid (two int64 arrays) is not the model's cost
    tracemalloc.start()
    try:
        scg = AugmentedSCG(
            situations=GridStates(odd.grid, "id"),
            failures=odd.failures,
            matrix=matrix,
            names=GridStates(odd.grid, "name"),
            sinks=("s5",),
            unseen=("s7",),
            odd=odd,
        )
        assert scg.index("a0=v1,a1=v0,a2=v0,a3=v0,a4=v0,a5=v3") == 100_003
        assert scg.index("s1000000") == 999_999 and scg.index("f2") == 1_000_001
        assert scg.label("s17")[16] and scg.label("f1")[1_000_000]
        assert scg.states[-1] == "f2" and "s999999" in scg.situations
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 16 * 2**20  # a million ids alone take some 57 MB, their names 80 MB more
