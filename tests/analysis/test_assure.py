"""The GSN assurance case: well formed, and never a solved goal the evidence does not support."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from save_odd.analysis import data_needed, synthesise
from save_odd.analysis.assure import assurance_case, case_problems
from save_odd.cli.app import run_app
from save_odd.engine import check
from save_odd.engine.check import normalise_properties
from save_odd.engine.robust import robust_check
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import counted_scg, random_scg

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PROPS = ['P<0.3 [ F<=20 "f1" ]', 'P=? [ F<=5 "f2" ]']


def _supported(case_elements: dict[str, dict[str, object]], goal: str) -> bool:
    return bool(case_elements[goal].get("supportedBy"))


def test_structure_and_statuses_of_a_point_check() -> None:
    scg = random_scg(4, 12)
    props = normalise_properties(PROPS)
    result = check(scg, props)
    case = assurance_case(scg, result)
    assert case_problems(case.elements) == []
    assert len(case.elements) == len(set(case.elements))
    for j in range(len(props)):
        for i, sid in enumerate(result.situations):
            goal = f"G_p{j + 1}_{sid}"
            failed = bool(result.violated[i, j])
            assert case.status[(f"p{j + 1}", sid)] == ("failed" if failed else "solved")
            assert _supported(case.elements, goal) is not failed  # a failure is never solved
            assert bool(case.elements[goal].get("undeveloped")) is failed


def test_learned_model_leaves_thin_situations_undeveloped() -> None:
    scg = counted_scg(2, 15)
    props = normalise_properties(PROPS)
    robust = robust_check(scg, props, 0.9)
    needed = data_needed(scg, props, 0.9, result=robust)
    case = assurance_case(scg, check(scg, props), robust=robust, needed=needed)
    assert case_problems(case.elements) == []
    prior = set(scg.prior_dominated)
    unseen = set(scg.unseen)
    for (req, sid), status in case.status.items():
        j = int(req[1:]) - 1
        i = scg.situations.index(sid)
        goal = case.elements[f"G_{req}_{sid}"]
        if status == "solved":  # solved only on full evidence: no doubt left anywhere
            assert sid not in prior and sid not in unseen
            assert not robust.violated[i, j] and needed.additional[i, j] == 0
            (solution,) = goal["supportedBy"]
            assert "robust interval" in case.elements[solution]["text"]
        else:
            assert goal["undeveloped"] is True and "NOT SUPPORTED" in goal["text"]
    assert "C_confidence" in case.elements["G_top"]["inContextOf"]


def test_synthesis_blocked_situations_are_the_strategy() -> None:
    scg = random_scg(1, 10)
    synthesis = synthesise(scg, PROPS[:1], max_sinks=3)
    model = scg.with_sinks(synthesis.sinks)
    case = assurance_case(model, check(model, PROPS[:1]), synthesis=synthesis)
    assert case_problems(case.elements) == []
    assert case.elements["G_top"]["supportedBy"] == ["S_synthesis"]
    strategy = case.elements["S_synthesis"]["supportedBy"]
    assert strategy == [*(f"G_blocked_{s}" for s in synthesis.sinks), "S_requirements"]


def test_problems_are_found() -> None:
    bad = {
        "G_top": {"text": "t", "supportedBy": ["G_x", "C_a"]},
        "G_x": {"text": "x"},
        "C_a": {"text": "c"},
        "Q": {"text": ""},
    }
    problems = case_problems(bad)
    assert any("G_x: needs supportedBy or undeveloped" in p for p in problems)
    assert any("supportedBy C_a is a Context" in p for p in problems)
    assert any("Q: no gsn2x prefix" in p for p in problems)
    assert any("one top goal" in p for p in problems)


def test_cli_writes_case_and_evidence_that_resolve(tmp_path: Path) -> None:
    odd = ODD.from_yaml(EXAMPLES / "maritime" / "odd.yaml")
    base = random_scg(7, odd.n_situations, attributes=False)
    scg = AugmentedSCG.from_matrix(
        base.dense_matrix(),
        states=[*odd.situation_ids(), "f1", "f2"],
        failures=["f1", "f2"],
        odd=odd,
    )
    scg.save(tmp_path / "m.json")
    out = tmp_path / "run" / "case.gsn.yaml"
    out.parent.mkdir()
    argv = [
        "assure",
        str(tmp_path / "m.json"),
        "-o",
        str(out),
        "--html",
        str(out.parent / "a.html"),
    ]
    assert run_app([*argv, "-p", PROPS[0], "--synthesise"]) == 0
    elements = yaml.safe_load(out.read_text())
    assert case_problems(elements) == []
    evidence = json.loads((out.parent / "case.gsn.evidence.json").read_text())
    for node in elements.values():  # every url resolves: the file, then the JSON pointer
        url = node.get("url")
        if url is None:
            continue
        name, _, pointer = url.partition("#")
        assert (out.parent / name).exists()
        target = evidence
        for part in filter(None, pointer.split("/")):
            target = target[int(part)] if isinstance(target, list) else target[part]
    assert "a.html#assurance" in elements["C_model"]["text"]
    assert "id='assurance'" in (out.parent / "a.html").read_text()
    assert "density_a=" in json.dumps(elements)  # situations named by the ODD
    # the run folder's report shows the case as a section
    assert run_app(["report", str(out.parent)]) == 0
    assert "Assurance case" in (out.parent / "report.html").read_text()


def test_cli_bad_input_writes_nothing(tmp_path: Path) -> None:
    random_scg(1, 4).save(tmp_path / "m.json")
    out = tmp_path / "case.gsn.yaml"
    assert run_app(["assure", str(tmp_path / "m.json"), "-o", str(out), "-p", "P<<1 [F f1]"]) == 2
    assert run_app(["assure", str(tmp_path / "nope.json"), "-o", str(out), "-p", PROPS[0]]) == 2
    assert not out.exists() and not (tmp_path / "case.gsn.evidence.json").exists()
    assert np.isfinite(1.0)
