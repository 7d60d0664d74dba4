from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from save_odd.runtime import MapeLoop, RecordingSystem

SRC = Path(__file__).resolve().parents[2] / "src"
HERE = Path(__file__).resolve().parent

CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path[:0] = [{src!r}, {here!r}]
    import numpy as np
    import conftest
    from stream import stream
    from save_odd.runtime import MapeLoop, RecordingSystem, RuntimeConfig
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG

    odd = ODD.from_dict(conftest.ODD_SPEC)
    ids = [s.id for s in odd.situations]
    def scg(seed):
        return AugmentedSCG.from_counts(conftest.base_counts(seed), situations=ids,
            failures=["f1"], estimator="bayes", alpha=0.1, odd=odd)
    config = RuntimeConfig(properties=conftest.PROPS, forgetting=0.9, max_sinks=2,
                           snapshot_every=7)
    loop = MapeLoop.open({db!r}, model=scg(0), managed=RecordingSystem(), config=config,
                         candidates={{"a": scg(0), "b": scg(1)}}, controller="a")
    for obs in stream():
        loop.step(obs)
        print(obs.seq, flush=True)
        time.sleep(0.004)
        if obs.seq >= {stop}:  # wait to be killed: however slow the parent, it kills mid-run
            sys.stdin.readline()
    """
)


def run_reference(tmp_path, model, other, config, obs):
    loop = MapeLoop.open(
        tmp_path / "ref.sqlite",
        model=model,
        managed=RecordingSystem(),
        config=config,
        candidates={"a": model, "b": other},
        controller="a",
    )
    loop.run(obs)
    return loop


def test_killed_loop_resumes_without_loss_or_repeat(tmp_path, model, other, config):
    from .stream import stream

    db = tmp_path / "k.sqlite"
    code = CHILD.format(src=str(SRC), here=str(HERE), db=str(db), stop=140)
    child = subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    assert child.stdout is not None
    last = 0
    for line in child.stdout:
        last = int(line)
        if last >= 140:  # past the injected violation (seq 120): decisions were made
            os.kill(child.pid, signal.SIGKILL)
            break
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL, "the child must be killed mid-run"
    obs = stream()
    managed = RecordingSystem()
    loop = MapeLoop.open(
        db,
        model=model,
        managed=managed,
        config=config,
        candidates={"a": model, "b": other},
        controller="a",
    )
    resumed_at = loop.state.last_seq
    assert last <= resumed_at < len(obs)  # nothing acknowledged was lost
    assert managed.calls[0] == (loop.state.controller, loop.state.blocked)
    decisions = loop.run(obs)  # the managed system re-sends everything
    assert all(d.replayed for d in decisions[:resumed_at])
    assert not any(d.replayed for d in decisions[resumed_at:])
    ref = run_reference(tmp_path, model, other, config, obs)
    assert loop.knowledge.transitions() == ref.knowledge.transitions()
    assert loop.knowledge.decisions() == ref.knowledge.decisions()
    assert any(d["kind"] == "adapt" for d in ref.knowledge.decisions())
    assert [e for e in loop.knowledge.events()] == [e for e in ref.knowledge.events()]
    assert np.array_equal(loop.scg.counts, ref.scg.counts)
    assert np.array_equal(loop.knowledge.counts(), ref.knowledge.counts())
    assert loop.state == ref.state
    loop.close()
    ref.close()
