from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd.engine import check, export_prism, label_identifiers, prism_model
from save_odd.engine.check import normalise_properties
from save_odd.engine.prism import prism_property
from save_odd.errors import LimitError, UnknownLabelError, UnknownStateError
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg, rank_one_scg

PROPS = [
    'P<0.99 [ F<=50 "f1" ]',
    'P>=0.96 [ G<=50 !"f2" ]',
    'P=? [ "ttc=short" U<=10 "f1" ]',
    'P=? [ X "s2" ]',
    'P=? [ F "f1" ]',
    'P=? [ G<=5 !"out_of_odd" ]',
]


def test_model_text(small_scg: AugmentedSCG) -> None:
    text = prism_model(small_scg)
    assert text.count("module ") == 1 and "endmodule" in text
    assert "init_situation" not in text and "s : [0..4];" in text
    assert "init s<=2 endinit" in text  # every situation (s=0..2) is an initial state
    single = prism_model(small_scg, initial="s1")
    assert "const int init_situation = 0;" in single and "endinit" not in single
    assert "s : [0..4] init init_situation;" in single
    assert "[] s=0 -> 0.5:(s'=0) + 0.4:(s'=1) + 0.1:(s'=3); // s1" in text
    assert "[] s=3 -> 1.0:(s'=3); // f1" in text
    assert 'label "ttc_short" = s=1; // ttc=short' in text
    assert 'label "f1" = s=3;' in text
    assert 'label "failure" = (s>=3 & s<=4);' in text
    assert 'label "sink" = false;' in text
    assert "Turn" not in text
    assert "const int init_situation = 2;" in prism_model(small_scg, initial="s3")
    with pytest.raises(UnknownStateError):
        prism_model(small_scg, initial="f1")


def test_label_identifiers_unique() -> None:
    ids = label_identifiers(["a=b", "a_b", "init", "1x", "a-b"])
    assert ids == {"a=b": "a_b", "a_b": "a_b_2", "init": "init_label", "1x": "l_1x", "a-b": "a_b_3"}


def test_globally_rewritten_for_storm() -> None:
    (p,) = normalise_properties(['P=? [ G<=4 "a" ]'])
    line = prism_property(p, {"a": "a"}, "p1")
    assert line.startswith('"p1_complement": P=? [ F<=4 !("a") ];')


def test_export_writes_files(tmp_path: Path, small_scg: AugmentedSCG) -> None:
    props = normalise_properties(PROPS[:2])
    ids = export_prism(small_scg, tmp_path / "m.pm", props, tmp_path / "p.pctl", every=None)
    assert ids["ttc=short"] == "ttc_short"
    lines = (tmp_path / "p.pctl").read_text().splitlines()
    assert lines[1] == '"p1": P<0.99 [ F<=50 "f1" ];'
    assert lines[2].startswith('"p2": P<=0.04 [ F<=50 "f2" ];')
    export_prism(small_scg, None, props, tmp_path / "q.pctl")  # PRISM: every situation
    lines = (tmp_path / "q.pctl").read_text().splitlines()
    assert lines[2] == '"p1": filter(printall, P<0.99 [ F<=50 "f1" ], "situation");'
    export_prism(small_scg, None, props, tmp_path / "r.pctl", every="storm")
    assert (
        '"p1": filter(values, P<0.99 [ F<=50 "f1" ], "situation");'
        in (tmp_path / "r.pctl").read_text().splitlines()
    )
    with pytest.raises(UnknownLabelError):
        export_prism(small_scg, None, normalise_properties(['P=? [ F "zz" ]']), None)


@pytest.mark.parametrize("seed", range(3))
def test_storm_checks_exported_model_to_same_values(tmp_path: Path, seed: int) -> None:
    stormpy = pytest.importorskip("stormpy")
    scg = random_scg(seed, 12, sinks=1, self_loops=1, unreachable=2, no_failure_rows=1)
    props = normalise_properties(PROPS)
    native = check(scg, props)
    queries = normalise_properties([p.query() for p in props])
    for initial in scg.situations[:6]:
        export_prism(
            scg, tmp_path / "m.pm", queries, tmp_path / "p.pctl", initial=initial, every=None
        )
        program = stormpy.parse_prism_program(str(tmp_path / "m.pm"))
        parsed = stormpy.parse_properties((tmp_path / "p.pctl").read_text(), program)
        assert len(parsed) == len(props)
        model = stormpy.build_model(program, parsed)
        (init,) = list(model.initial_states)
        for j, storm_prop in enumerate(parsed):
            result = stormpy.model_checking(model, storm_prop, only_initial_states=True)
            value = float(result.get_value(init))
            if storm_prop.get_name().endswith("_complement"):
                value = 1.0 - value
            tolerance = 1e-6 if props[j].is_bounded_path is False else 1e-12
            assert value == pytest.approx(native.value(initial, j), abs=tolerance)


def test_exported_bounded_properties_parse_in_storm(
    tmp_path: Path, small_scg: AugmentedSCG
) -> None:
    stormpy = pytest.importorskip("stormpy")
    props = normalise_properties(PROPS)
    export_prism(small_scg, tmp_path / "m.pm", props, tmp_path / "p.pctl", initial="s1", every=None)
    program = stormpy.parse_prism_program(str(tmp_path / "m.pm"))
    parsed = stormpy.parse_properties((tmp_path / "p.pctl").read_text(), program)
    assert [p.get_name() for p in parsed] == ["p1", "p2", "p3", "p4", "p5", "p6_complement"]
    model = stormpy.build_model(program, parsed)
    native = check(small_scg, props)
    (init,) = list(model.initial_states)
    for j in (0, 1):  # bounded properties: Storm's verdict matches ours (p2 via the rewrite)
        result = stormpy.model_checking(model, parsed[j], only_initial_states=True)
        satisfied = bool(result.get_truth_values_vector()[init])
        assert satisfied is not bool(native.violated[0, j])


@pytest.mark.parametrize("seed", range(3))
def test_one_storm_run_gives_every_situation(tmp_path: Path, seed: int) -> None:
    """Every situation initial, the properties filtered over them: one build and one check
    per property give the whole table, equal to the native engine's."""
    stormpy = pytest.importorskip("stormpy")
    scg = random_scg(seed, 15, sinks=1, self_loops=1, unreachable=2, no_failure_rows=1)
    props = normalise_properties(PROPS)
    native = check(scg, props)
    queries = normalise_properties([p.query() for p in props])
    export_prism(scg, tmp_path / "m.pm", queries, tmp_path / "p.pctl", every="storm")
    program = stormpy.parse_prism_program(str(tmp_path / "m.pm"))
    parsed = stormpy.parse_properties((tmp_path / "p.pctl").read_text(), program)
    model = stormpy.build_model(program)  # every label, not only those the properties name
    assert model.nr_states == scg.n_states  # unreachable situations are built too
    assert len(list(model.labeling.get_states("situation"))) == scg.n_situations
    assert len(model.initial_states) == scg.n_situations
    state_of = {s: next(iter(model.labeling.get_states(s))) for s in scg.situations}
    sound, exact = stormpy.environments.sound(), stormpy.environments.exact()
    exact_model = (
        stormpy.build_model(program.convert_to_exact())
        if hasattr(program, "convert_to_exact")
        else None
    )
    for j, storm_prop in enumerate(parsed):
        unbounded = props[j].is_bounded_path is False
        target = exact_model if unbounded and exact_model is not None else model
        env = exact if target is exact_model else sound
        result = stormpy.model_checking(
            target, storm_prop, only_initial_states=False, environment=env
        )
        values = [float(v) for v in result.get_value_vector()]
        complement = storm_prop.get_name().endswith("_complement")
        tolerance = 1e-6 if unbounded and target is model else 1e-9
        for sid, state in state_of.items():
            value = 1.0 - values[state] if complement else values[state]
            assert value == pytest.approx(native.value(sid, j), abs=tolerance)


def test_rank_one_model_exports_as_its_explicit_twin(tmp_path: Path) -> None:
    model = rank_one_scg(3, 20, support=6, unseen=1, sinks=1)
    twin = AugmentedSCG.from_matrix(
        model.matrix.tocsr(),
        states=model.states,
        failures=model.failures,
        labels={
            k: [model.states[i] for i in np.flatnonzero(model.label(k))]
            for k in ("ttc=short", "out_of_odd")
        },
    ).with_sinks(model.sinks)
    assert prism_model(model) == prism_model(twin)


def test_prism_export_refuses_a_model_too_big_to_write_out(tmp_path: Path) -> None:
    model = rank_one_scg(0, 10_000, successors=3)  # the prior on every state: 10^8 entries
    target = tmp_path / "model.pm"
    with pytest.raises(LimitError) as caught:
        export_prism(model, target, normalise_properties(['P<0.5 [ F<=5 "f1" ]']))
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("PRISM export needs every transition written out")
    assert "10002-state model" in message and "MAX_EXPLICIT_TRANSITIONS" in message
    assert not target.exists()
