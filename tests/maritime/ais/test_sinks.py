"""Sinks: the in-process loop decides on the monitor's rows; tokens; the service client."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from save_odd.errors import SaveOddError
from save_odd.maritime.ais.live import StepRow
from save_odd.maritime.ais.sinks import (
    DecisionSink,
    LoopSink,
    ServiceSink,
    empty_model,
    observation_of,
    read_token,
)
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG

ODD_FILE = Path(__file__).resolve().parents[3] / "examples" / "maritime" / "odd.yaml"


def _row(k: int, count_b: float, failure: str | None = None, episode: int = 10) -> StepRow:
    values = {"count_a": 1.0, "count_b": count_b, "ttc_s": math.inf}
    return StepRow(k, k * 60.0, 5, values, failure, None, None, None, episode)


def test_observations_carry_raw_values_and_deterministic_numbers() -> None:
    obs = observation_of(_row(100, 2.0, "f1"), index=1)
    assert (obs.seq, obs.t, obs.stream, obs.failure) == (1601, 6000.0, 10, "f1")
    assert obs.values == {"count_a": 1.0, "count_b": 2.0, "ttc_s": math.inf}


def test_the_loop_in_process_decides_and_resumes(tmp_path: Path) -> None:
    odd = ODD.from_yaml(ODD_FILE)
    rows = [_row(1, 0.0), _row(2, 2.0), _row(3, 20.0), _row(4, 2.0, "f1")]
    sink = LoopSink(tmp_path / "k.sqlite", odd, properties=['P<0.5 [ F<5 "f1" ]'])
    assert isinstance(sink, DecisionSink)
    try:
        decisions = sink.observe([observation_of(r) for r in rows])
    finally:
        sink.close()
    names = {s.id: s.name for s in odd.situations}
    assert [names.get(d.situation or "") for d in decisions] == [
        "density_a=low,density_b=none,ttc=long",
        "density_a=low,density_b=low,ttc=long",
        None,  # 20 small craft: out of the ODD
        "density_a=low,density_b=low,ttc=long",
    ]
    assert all(d.kind != "reject" for d in decisions)
    again = LoopSink(tmp_path / "k.sqlite", odd, properties=['P<0.5 [ F<5 "f1" ]'])
    try:  # the same rows again: replayed from the knowledge base, not counted twice
        replayed = again.observe([observation_of(r) for r in rows])
        assert all(d.replayed for d in replayed) and again.loop.state.transitions == 2
    finally:
        again.close()


def test_an_scg_of_another_odd_is_refused(tmp_path: Path) -> None:
    odd = ODD.from_yaml(ODD_FILE)
    other = AugmentedSCG.from_counts([[1.0, 0.0], [0.0, 1.0]], situations=["a", "b"])
    with pytest.raises(SaveOddError, match="not the ODD's situations"):
        LoopSink(tmp_path / "k.sqlite", odd, model=other)
    assert empty_model(odd).states[-2:] == ("f1", "f2")


def test_the_token_comes_from_a_file_or_the_environment(tmp_path: Path) -> None:
    f = tmp_path / "token"
    f.write_text("  secret \nignored\n", encoding="utf-8")
    assert read_token({"SAVE_ODD_TOKEN": "env"}, f) == "secret"
    assert read_token({"SAVE_ODD_TOKEN": " env "}, None) == "env"
    assert read_token({}, None) is None


@pytest.mark.parametrize(("text", "message"), [(None, "cannot read"), ("  \n", "is empty")])
def test_bad_token_files(tmp_path: Path, text: str | None, message: str) -> None:
    f = tmp_path / "token"
    if text is not None:
        f.write_text(text, encoding="utf-8")
    with pytest.raises(SaveOddError, match=message):
        read_token({}, f)


def test_the_service_sink_uses_the_client(monkeypatch: pytest.MonkeyPatch) -> None:
    client = pytest.importorskip("save_odd.runtime.client")
    calls: list[object] = []

    class Fake:
        def __init__(self, url: str, *, token: str | None = None, timeout: float = 10.0) -> None:
            calls.append((url, token, timeout))

        def observe(self, obs: object) -> list[object]:
            calls.append(obs)
            return []

    monkeypatch.setattr(client, "SaveClient", Fake)
    sink = ServiceSink("http://127.0.0.1:1", token="t")
    assert sink.observe([observation_of(_row(1, 0.0))]) == []
    assert calls[0] == ("http://127.0.0.1:1", "t", 10.0)


def test_without_the_client_the_service_sink_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "save_odd.runtime.client", None)
    with pytest.raises(SaveOddError, match="--serve needs the service client"):
        ServiceSink("http://127.0.0.1:1")
