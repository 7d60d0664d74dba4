"""UMB and DRN files: Storm reads what SAVE writes and agrees with the native engine on every
situation; SAVE reads them back as SCGs; bad or foreign files are one-line errors."""

from __future__ import annotations

import inspect
import io
import json
import tarfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from save_odd.engine.check import native_state_values, normalise_properties
from save_odd.engine.storm import storm_query
from save_odd.errors import LimitError, ScgFormatError
from save_odd.experiments.paths import bundled_paper_dir
from save_odd.scg import AugmentedSCG, read_authors_csv
from save_odd.scg.drn import drn_text, read_drn, write_drn
from save_odd.scg.explicit_files import ID_LABELS
from save_odd.scg.imports import markov_format, read_markov_file
from save_odd.scg.synthetic import counted_scg, random_scg
from save_odd.scg.umb import read_umb, write_umb

stormpy = pytest.importorskip("stormpy")

PROPERTIES = [
    'P<0.99 [ F<=50 "f1" ]',
    'P>=0.96 [ G<=20 !"f2" ]',
    'P=? [ !"ttc_short" U<=10 "f1" ]',
    'P=? [ X "failure" ]',
    'P=? [ F "f1" ]',
]


def _build(path: Path, kind: str, exact: bool) -> object:
    """Storm's model of the file: float64, or exact rationals (for unbounded properties, as
    the storm engine checks them)."""
    if kind == "drn":
        return (
            stormpy.build_model_from_drn[stormpy.Rational](str(path))
            if exact
            else stormpy.build_model_from_drn(str(path))
        )
    storage = inspect.getmodule(stormpy.build_model_from_umb).storage  # type: ignore[union-attr]
    options = storage.UmbImportOptions()
    if exact:
        options.value_type = storage.UmbImportValueType.RATIONAL
    return stormpy.build_model_from_umb(str(path), options=options)


def _storm_values(path: Path, kind: str, scg: AugmentedSCG, props: list[str]) -> np.ndarray:
    """Every situation's value of each property, as Storm computes it from the file."""
    parsed = normalise_properties(props)
    out = np.empty((scg.n_situations, len(parsed)))
    for exact in (False, True):
        if all(prop.is_bounded_path == exact for prop in parsed):
            continue
        model: Any = _build(path, kind, exact)
        assert model.nr_states == scg.n_states
        assert list(model.initial_states) == list(range(scg.n_situations))
        names = {name: name for name in model.labeling.get_labels()}
        env = stormpy.environments.exact() if exact else stormpy.environments.sound()
        for j, prop in enumerate(parsed):
            if prop.is_bounded_path == exact:
                continue
            query, complement = storm_query(prop.path, names)
            formula = stormpy.parse_properties(query)[0]
            result = stormpy.model_checking(
                model, formula, only_initial_states=False, environment=env
            )
            values = np.array([float(v) for v in result.get_value_vector()])[: scg.n_situations]
            out[:, j] = 1.0 - values if complement else values
    return out


def _usable(scg: AugmentedSCG, props: list[str]) -> list[str]:
    """The properties whose labels mark some state (DRN cannot declare an empty label).

    The files name ``ttc=short`` as ``ttc_short`` (Storm's property language takes no ``=``).
    """
    return [p for p in props if "ttc_short" not in p or scg.label("ttc=short").any()]


def _agree(tmp_path: Path, scg: AugmentedSCG, props: list[str] = PROPERTIES) -> None:
    props = _usable(scg, props)
    ours = [p.replace("ttc_short", "ttc=short") for p in props]
    native = native_state_values(scg, normalise_properties(ours))[: scg.n_situations]
    for kind, write in (("umb", write_umb), ("drn", write_drn)):
        path = tmp_path / f"model.{kind}"
        write(scg, path)
        storm = _storm_values(path, kind, scg, props)
        np.testing.assert_allclose(storm, native, atol=1e-9, rtol=0, err_msg=kind)


@pytest.mark.parametrize("seed", range(6))
def test_storm_agrees_on_random_models(tmp_path: Path, seed: int) -> None:
    scg = random_scg(seed, 5 + 7 * seed, sparse=seed % 2 == 1, sinks=seed % 3)
    _agree(tmp_path, scg)


def test_storm_agrees_on_learned_models(tmp_path: Path) -> None:
    for seed, estimator in ((1, "bayes"), (2, "mle")):
        _agree(tmp_path, counted_scg(seed, 30, estimator))


@pytest.mark.parametrize("name", ["pre-deploy-counts-0.csv", "pre-deploy-counts-7.csv"])
def test_storm_agrees_on_the_authors_models(tmp_path: Path, name: str) -> None:
    scg = read_authors_csv(bundled_paper_dir() / name)
    _agree(tmp_path, scg, [p for p in PROPERTIES if "ttc" not in p])


def _learned_sparse(n: int, seed: int) -> AugmentedSCG:
    """A model learnt (MLE) from sparse counts: about 4 successors per situation."""
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n), 4)
    cols = rng.integers(0, n + 2, size=rows.size)
    counts = sp.csr_array(
        (rng.integers(1, 30, size=rows.size).astype(float), (rows, cols)), shape=(n + 2, n + 2)
    )
    situations = [f"s{i + 1}" for i in range(n)]
    return AugmentedSCG.from_counts(
        counts, situations=situations, failures=["f1", "f2"], estimator="mle"
    )


@pytest.mark.parametrize(("kind", "n"), [("umb", 100_000), ("drn", 10_000)])
def test_storm_agrees_on_a_big_sparse_learned_model(tmp_path: Path, kind: str, n: int) -> None:
    """10^5 situations through UMB; DRN at 10^4, as Storm's DRN parser takes about a second
    per 1,500 states on the shared test machine (benchmarks/formats.py times it at 10^5)."""
    scg = _learned_sparse(n, 11)
    assert scg.is_sparse
    props = ['P=? [ F<=20 "f1" ]', 'P=? [ X "failure" ]']
    native = native_state_values(scg, normalise_properties(props))[: scg.n_situations]
    for write in (write_umb if kind == "umb" else write_drn,):
        path = tmp_path / f"big.{kind}"
        write(scg, path)
        storm = _storm_values(path, kind, scg, props)
        np.testing.assert_allclose(storm, native, atol=1e-9, rtol=0, err_msg=kind)
    # beyond ID_LABELS the ids are positions (UMB: the state valuation), not a label each
    assert scg.n_situations > ID_LABELS
    if kind == "umb":
        model = stormpy.build_model_from_umb(str(tmp_path / "big.umb"))
        assert "s5" not in model.labeling.get_labels()
        assert "situation=5" in model.state_valuations.to_string(4)


def test_situations_are_labelled_by_their_ids(tmp_path: Path) -> None:
    scg = random_scg(3, 9)
    for kind, write in (("umb", write_umb), ("drn", write_drn)):
        path = tmp_path / f"m.{kind}"
        write(scg, path)
        build = stormpy.build_model_from_umb if kind == "umb" else stormpy.build_model_from_drn
        model = build(str(path))
        for i, sid in enumerate(scg.situations):
            assert list(model.labeling.get_states(sid)) == [i]
        assert list(model.labeling.get_states("f2")) == [scg.index("f2")]


@pytest.mark.parametrize("kind", ["umb", "drn"])
def test_round_trip_as_an_scg(tmp_path: Path, kind: str) -> None:
    scg = counted_scg(4, 25)
    path = tmp_path / f"m.{kind}"
    (write_umb if kind == "umb" else write_drn)(scg, path)
    assert markov_format(path) == kind
    back = read_markov_file(path)
    assert tuple(back.states) == tuple(scg.states)
    assert back.failures == scg.failures
    np.testing.assert_array_equal(back.dense_matrix(), scg.dense_matrix())
    assert set(back.extra_labels["ttc_short"]) == set(
        scg.states[i] for i in np.flatnonzero(scg.label("ttc=short"))
    )


def test_foreign_dtmc_failures_by_label(tmp_path: Path) -> None:
    """A DTMC from another tool: two goal states of one label become one failure."""
    text = (
        "@type: DTMC\n@parameters\n\n@reward_models\nr\n@nr_states\n4\n@nr_choices\n4\n@model\n"
        "state 0 [1] init start\n\taction 0 [0]\n\t\t1 : 0.5\n\t\t2 : 0.25\n\t\t3 : 0.25\n"
        "state 1 [1]\n\taction 0 [0]\n\t\t0 : 1\n"
        "state 2 [0] crash\n\taction 0\n\t\t0 : 1\n"
        "state 3 crash\n\taction 0\n\t\t3 : 1\n"
    )
    path = tmp_path / "foreign.drn"
    path.write_text(text)
    with pytest.raises(ScgFormatError, match="--failure"):
        read_drn(path)
    scg = read_drn(path, ["crash"])
    assert tuple(scg.states) == ("s1", "s2", "crash")
    np.testing.assert_allclose(scg.dense_matrix()[0], [0.0, 0.5, 0.5])
    assert scg.extra_labels["start"] == frozenset({"s1"})


def test_robust_umb_has_intervals(tmp_path: Path) -> None:
    scg = counted_scg(5, 12)
    lower, upper = scg.intervals(0.95)
    write_umb(scg, tmp_path / "r.umb", intervals=(lower, upper))
    model: Any = _build(tmp_path / "r.umb", "umb", exact=False)
    assert type(model).__name__.endswith("Interval")
    row = {e.column: e.value for e in model.transition_matrix.get_row(0)}
    for j, bound in row.items():
        assert bound.lower() == pytest.approx(lower[0, j], abs=1e-12)
        assert bound.upper() == pytest.approx(upper[0, j], abs=1e-12)
    with pytest.raises(ScgFormatError, match="double"):
        read_umb(tmp_path / "r.umb")


def test_model_too_big_is_refused_before_writing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import save_odd.scg.explicit_files as ef

    monkeypatch.setattr(ef, "MAX_FILE_TRANSITIONS", 10)
    with pytest.raises(LimitError, match="transitions"):
        drn_text(random_scg(1, 8))


def _umb_with(tmp_path: Path, change: dict[str, object] | None = None, drop: str = "") -> Path:
    source = tmp_path / "ok.umb"
    write_umb(random_scg(2, 4), source)
    out = tmp_path / "bad.umb"
    with tarfile.open(source) as old, tarfile.open(out, "w") as new:
        for info in old.getmembers():
            if info.name == drop:
                continue
            data = old.extractfile(info).read()  # type: ignore[union-attr]
            if info.name == "index.json" and change:
                doc = json.loads(data)
                doc["transition-system"].update(change)
                data = json.dumps(doc).encode()
            info.size = len(data)
            new.addfile(info, io.BytesIO(data))
    return out


@pytest.mark.parametrize(
    ("change", "drop", "message"),
    [
        ({"#players": 1, "#choices": 6}, "", "0 players|no DTMC|not a UMB index"),
        ({"#choices": 7}, "", "MDP|state-to-choices"),
        ({"time": "stochastic"}, "", "no DTMC|not a UMB index"),
        ({"#branches": 99}, "", "bytes, expected"),
        (None, "branch-to-target.bin", "no branch-to-target.bin"),
        (None, "index.json", "no index.json"),
    ],
)
def test_bad_umb_is_one_line(
    tmp_path: Path, change: dict[str, object] | None, drop: str, message: str
) -> None:
    path = _umb_with(tmp_path, change, drop)
    with pytest.raises(ScgFormatError, match=message) as info:
        read_umb(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("@type: MDP\n", "only a DTMC"),
        ("@type: DTMC\n@parameters\np q\n", "parametric"),
        ("@type: DTMC\n@nr_states\n2\n@model\nstate 0\n\taction 0\n\t\t1 : 1\n", "lists 1 states"),
        (
            "@type: DTMC\n@nr_states\n1\n@model\nstate 0 f\n\taction 0\n\t\t0 : 1\n\taction 1\n",
            "second action",
        ),
        ("@type: DTMC\n@nr_states\n1\n@model\nstate 0 f\n\taction 0\n\t\t0 : x\n", "line 7"),
        ('@type: DTMC\n@nr_states\n1\n@model\nstate 0 "f\n\taction 0\n\t\t0 : 1\n', "quotes"),
        (
            "@type: DTMC\n@nr_states\n2\n@model\nstate 0 f\n\taction 0\n\t\t5 : 1\n"
            "state 1\n\taction 0\n\t\t1 : 1\n",
            "outside",
        ),
        (
            "@type: DTMC\n@nr_states\n2\n@model\nstate 0 f\n\taction 0\n\t\t0 : 1\n"
            "state 1\n\taction 0\n\t\t1 : 0.5\n",
            "sum|stochastic",
        ),
    ],
)
def test_bad_drn_is_one_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.drn"
    path.write_text(text)
    with pytest.raises(ScgFormatError, match=message) as info:
        read_drn(path, ["f"])
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_foreign_file_is_neither(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text('{"states": []}')
    with pytest.raises(ScgFormatError, match="neither a UMB archive nor a DRN"):
        read_markov_file(path)
