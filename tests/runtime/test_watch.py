"""The world watch: the controller in force judged again on the twin when the world shifts."""

from __future__ import annotations

from collections.abc import Mapping

import pytest

from save_odd.runtime import MapeLoop, RecordingSystem, RuntimeConfig
from save_odd.runtime.watch import world_moved
from save_odd.scg import AugmentedSCG

from .stream import stream


class FakeTwin:
    """A twin whose world the test sets; it serves ``models`` in a moved world, else ``calm``."""

    def __init__(self, calm: Mapping[str, AugmentedSCG], moved: Mapping[str, AugmentedSCG]):
        self.calm, self.moved = dict(calm), dict(moved)
        self.now: dict[str, float] | None = None
        self.asked: list[str] = []
        self.keyed = 0

    def world(self) -> dict[str, float] | None:
        return self.now

    def _models(self) -> dict[str, AugmentedSCG]:
        assert self.now is not None
        return self.moved if self.now["speed"] > 1.5 else self.calm

    def candidate(self, name: str) -> AugmentedSCG | None:
        self.asked.append(name)
        return None if self.now is None else self._models()[name]

    def candidates(self) -> Mapping[str, AugmentedSCG] | None:
        return None if self.now is None else self._models()

    def world_key(self) -> tuple[str, ...] | None:
        self.keyed += 1
        if self.now is None:
            return None
        return ("speedup:2",) if self.now["speed"] > 1.5 else ()


def open_watched(tmp_path, model, other, risky, shift: float | None, **options):
    twin = FakeTwin({"a": model, "b": other}, {"a": risky, "b": other})
    config = RuntimeConfig(
        properties=('P<0.5 [ F<10 "f1" ]',),
        selection="twin",
        world_shift=shift,
        max_sinks=0,
        check_every=1.0,
        **options,
    )
    loop = MapeLoop.open(
        tmp_path / "k.sqlite",
        model=model,
        managed=RecordingSystem(),
        config=config,
        candidates={"a": model, "b": other},
        controller="a",
        twin=twin,
    )
    return loop, twin


@pytest.mark.parametrize(
    ("now", "then", "moved"),
    [
        ({"v": 1.4}, {"v": 1.0}, False),
        ({"v": 1.6}, {"v": 1.0}, True),
        ({"v": 0.4}, {"v": 1.0}, True),
        ({"v": 0.0}, {"v": 0.0}, False),
        ({"v": 0.1}, {"v": 0.0}, True),
        ({"v": 1.0, "w": 2.0}, {"v": 1.0}, True),  # a quantity seen for the first time
    ],
)
def test_world_moved(now, then, moved):
    assert world_moved(now, then, 0.5) is moved


def test_a_shifted_world_plans_on_the_twin_before_any_failure(tmp_path, model, other, risky):
    # No failure is ever observed: the online model stays safe. When the twin's world moves
    # (speed 1 -> 2), the controller in force is judged on the twin's model of that world,
    # which violates the property in d=low,ttc=short (s3): the loop switches to b.
    loop, twin = open_watched(tmp_path, model, other, risky, 0.5)
    obs = stream(n=200, inject_at=10**6)
    twin.now = {"speed": 1.0}
    calm = loop.run(obs[:100])
    assert all(d.kind in ("keep", "recovered") for d in calm)
    assert loop.watch is not None and loop.watch.judgements == 1 and twin.asked == ["a"]
    twin.now = {"speed": 1.2}  # moved less than half: not judged again
    loop.run(obs[100:120])
    assert loop.watch.judgements == 1
    twin.now = {"speed": 2.0}
    later = loop.run(obs[120:])
    adapts = [d for d in later if d.kind == "adapt"]
    assert adapts and adapts[0].controller == "b"
    assert "world watch" in (adapts[0].reason or "")
    assert adapts[0].situation == "s3"  # the situation the twin's model violates
    assert loop.state.controller == "b"
    assert twin.asked[:2] == ["a", "a"] and twin.asked[-1] == "b"  # b judged once in force
    loop.close()


def test_without_a_shift_setting_the_twin_is_never_watched(tmp_path, model, other, risky):
    loop, twin = open_watched(tmp_path, model, other, risky, None)
    twin.now = {"speed": 2.0}
    decisions = loop.run(stream(n=200, inject_at=10**6))
    assert loop.watch is None and twin.asked == []
    assert all(d.kind != "adapt" for d in decisions)
    loop.close()


def open_reselecting(tmp_path, model, other, risky, calm_b=None):
    loop, twin = open_watched(
        tmp_path, model, other, risky, None, rank="risk", reselect_shift=0.1, world_half_life_s=5.0
    )
    if calm_b is not None:
        twin.calm["b"] = calm_b
    return loop, twin


def test_a_changed_world_selects_again_before_any_violation(tmp_path, model, other, risky):
    # No failure ever: the online model of a stays safe and the watch is off. When the twin
    # sets its simulator otherwise (speed 1 -> 2), every candidate is judged on the twin in
    # that world, and b, less risky there, is switched to.
    loop, twin = open_reselecting(tmp_path, model, other, risky)
    obs = stream(n=200, inject_at=10**6)
    twin.now = {"speed": 1.0}
    calm = loop.run(obs[:100])
    assert all(d.kind != "adapt" for d in calm)
    assert loop.change is not None and loop.change.readings == 1  # read once: it never moved
    assert loop.change.key == ()
    twin.now = {"speed": 2.0}
    later = loop.run(obs[100:])
    adapts = [d for d in later if d.kind == "adapt"]
    assert len(adapts) == 1 and adapts[0].controller == "b"
    assert "world changed (speedup:2)" in (adapts[0].reason or "")
    assert loop.state.controller == "b" and loop.change.key == ("speedup:2",)
    loop.close()


def test_the_world_started_in_never_selects_again(tmp_path, model, other, risky):
    # In the world the deployment starts in (key ()) b would be far less risky than a, but
    # the controller was chosen for that world: no re-selection however the means move.
    loop, twin = open_reselecting(tmp_path, model, other, risky)
    twin.calm["a"] = risky
    obs = stream(n=200, inject_at=10**6)
    twin.now = {"speed": 1.0}
    decisions = loop.run(obs[:100])
    twin.now = {"speed": 1.4}  # moved, read again, still the design-time world
    decisions += loop.run(obs[100:])
    assert all(d.kind != "adapt" for d in decisions)
    assert loop.change is not None and loop.change.readings == 2
    loop.close()


@pytest.mark.parametrize("drift_at", [4, 30])
def test_the_first_reading_comes_after_the_settling_time(tmp_path, model, other, risky, drift_at):
    # The first reading is the reference: taken after world_half_life_s (5 s, ten
    # observations). A drift before it (t = 2 s) is the world started in: no switch; one after
    # it (t = 15 s) switches.
    loop, twin = open_reselecting(tmp_path, model, other, risky)
    obs = stream(n=80, inject_at=10**6)
    twin.now = {"speed": 1.0}
    decisions = loop.run(obs[:drift_at])
    twin.now = {"speed": 2.0}
    decisions += loop.run(obs[drift_at:])
    adapts = [d for d in decisions if d.kind == "adapt"]
    assert loop.change is not None and loop.change.readings >= 1
    if drift_at < 10:
        assert not adapts and loop.change.key == ("speedup:2",)
    else:
        assert len(adapts) == 1 and adapts[0].t > obs[drift_at].t - 0.5
    loop.close()
