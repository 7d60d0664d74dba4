"""Fuzz: hypothesis-damaged run and campaign folders end in a correct result or one line.

A report on a run folder whose files were mutated at random (a field replaced by any JSON
value, NaN and negative numbers included, a field dropped, raw bytes) exits 0 with a report
or 2 with one line naming a file, never 3; a campaign folder whose replicate files were
mutated counts exactly the replicates that are still valid and reruns the others.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.cli.app import run_app
from save_odd.experiments import campaign
from save_odd.experiments.campaign import (
    CampaignSpec,
    ReplicateTask,
    campaign_id,
    load_replicates,
    replicate_problem,
    replicate_seed,
    run_campaigns,
)

DATA = Path(__file__).parent / "data"
FILES = ("metrics.json", "timeline.json", "rq2.json")

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**20), max_value=10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(node: Any, at: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [at]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*at, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            out += _paths(v, (*at, i))
    return out


@st.composite
def damage(draw: st.DrawFn, data: Any) -> bytes:
    kind = draw(st.sampled_from(["replace", "drop", "bytes"]))
    if kind == "bytes":
        return draw(st.binary(max_size=64))
    paths = _paths(data)
    path = draw(st.sampled_from(paths))
    data = json.loads(json.dumps(data))
    if not path:
        return json.dumps(draw(json_values)).encode()
    node = data
    for k in path[:-1]:
        node = node[k]
    if kind == "drop" and isinstance(node, dict):
        node.pop(path[-1], None)
    else:
        node[path[-1]] = draw(json_values)
    return json.dumps(data).encode()  # NaN and Infinity as Python writes them


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_damaged_run_folder_is_a_report_or_one_line(
    tmp_path_factory: pytest.TempPathFactory,
    capsys: pytest.CaptureFixture[str],
    data: st.DataObject,
) -> None:
    run = tmp_path_factory.mktemp("run")
    for name in FILES:
        shutil.copy(DATA / name, run / name)
    name = data.draw(st.sampled_from(FILES))
    (run / name).write_bytes(data.draw(damage(json.loads((DATA / name).read_text()))))
    capsys.readouterr()
    code = run_app(["report", str(run)])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith(f"error: {run}"), err
    else:
        assert (run / "report.html").is_file()
        text = (run / "report.html").read_text()
        assert ">nan<" not in text.lower() and " nan " not in text.lower()


SPEC = CampaignSpec(scenario="s.yaml", designs="d", ships=2, steps=50, seed=3)


def _replicate(index: int) -> dict[str, Any]:
    arm = {"f1": 1, "f2": 1, "violations": 0, "adaptations": 2, "failures": 2}
    return {
        "campaign": campaign_id(SPEC),
        "index": index,
        "seed": replicate_seed(SPEC.seed, index),
        "ships": 2,
        "steps": 50,
        "ship_hours": 0.05,
        "perturbations": ["crowd:2@0"],
        "arms": {a: dict(arm) for a in SPEC.arm_names()},
        "wall_s": 0.1,
    }


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_a_damaged_campaign_folder_reruns_exactly_the_damaged_replicates(
    tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    out = tmp_path_factory.mktemp("campaign")
    (out / "replicates").mkdir()
    damaged: set[int] = set()
    for r in range(3):
        content = json.dumps(_replicate(r)).encode()
        if data.draw(st.booleans()):
            content = data.draw(damage(_replicate(r)))
            try:
                parsed = json.loads(content)
            except ValueError:
                parsed = None
            if replicate_problem(parsed, SPEC, r) is not None:
                damaged.add(r)
        (out / "replicates" / f"r{r:05d}.json").write_bytes(content)
    assert set(load_replicates(SPEC, out, 3)) == {0, 1, 2} - damaged
    calls: list[int] = []

    def fake(task: ReplicateTask) -> dict[str, Any]:
        calls.append(task.index)
        return _replicate(task.index)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(campaign, "run_replicate", fake)
        (reps,) = run_campaigns([(SPEC, out)], 3)
    assert sorted(calls) == sorted(damaged)
    assert [r["index"] for r in reps] == [0, 1, 2]
    for r in reps:
        assert replicate_problem(r, SPEC, r["index"]) is None
        assert all(math.isfinite(float(a["failures"])) for a in r["arms"].values())
