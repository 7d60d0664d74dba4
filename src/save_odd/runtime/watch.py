"""The world watch: the controller in force judged again on the twin when the world shifts.

The online counts show a drift only through the failures it causes. The Monitor sees more:
the twin's world (other vessels' speeds, densities, compliance) moves within seconds of a
drift. When any of its quantities has moved by ``world_shift`` (a fraction) from the world
the controller in force was last judged in, the watch takes the twin's SCG of that controller
in the world now and checks it (with the blocked situations as sinks); the loop then judges
the current situation on that check too, and a violation there plans as one in the online
model does (:attr:`~save_odd.runtime.config.RuntimeConfig.world_shift`).

The world change is the watch's other use: when the twin would set its simulator otherwise
than for the world the controller in force was chosen in, Plan selects again on the twin
(:attr:`~save_odd.runtime.config.RuntimeConfig.reselect_shift`), violation or not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from save_odd.runtime.analyse import Analyser, CheckPoint
from save_odd.runtime.plan import CandidateSource
from save_odd.scg import AugmentedSCG

__all__ = ["WorldChange", "WorldWatch", "world_moved"]


def world_moved(now: Mapping[str, float], then: Mapping[str, float], shift: float) -> bool:
    """Whether a quantity of ``now`` differs from ``then`` by more than ``shift`` of it.

    A quantity new to ``now`` counts as moved; one at 0 then moves when it leaves 0.

    >>> world_moved({"v": 1.1}, {"v": 1.0}, 0.15), world_moved({"v": 1.2}, {"v": 1.0}, 0.15)
    (False, True)
    """
    for name, value in now.items():
        before = then.get(name)
        if before is None or not math.isfinite(before):
            return math.isfinite(value)
        moved = abs(value - before) > shift * abs(before) if before else value != 0.0
        if moved:
            return True
    return False


class WorldWatch:
    """The twin's check of the controller in force, refreshed when the world shifts.

    Args:
        source: The twin (one candidate's SCG in the world seen, and that world).
        shift: The fraction a world quantity must move by for a new judgement.
    """

    def __init__(self, source: CandidateSource, shift: float) -> None:
        self.source = source
        self.shift = shift
        self.world: dict[str, float] | None = None  # the world of the last judgement
        self.controller: str | None = None
        self.blocked: tuple[str, ...] = ()
        self.model: AugmentedSCG | None = None  # the twin's SCG of the controller, no sinks
        self.point: CheckPoint | None = None
        self.judgements = 0

    def refresh(
        self,
        controller: str,
        blocked: tuple[str, ...],
        analyser: Analyser,
        seq: int,
        t: float,
    ) -> None:
        """Judge ``controller`` again if the world moved, or it or the blocks changed."""
        world = self.source.world()
        if world is None:
            return
        same = controller == self.controller and self.world is not None
        if same and not world_moved(world, self.world or {}, self.shift):
            if blocked != self.blocked and self.model is not None:  # new sinks, same model
                self._check(self.model, blocked, analyser, seq, t)
            return
        model = self.source.candidate(controller)
        if model is None:
            return
        self.world, self.controller, self.model = dict(world), controller, model
        self.judgements += 1
        self._check(model, blocked, analyser, seq, t)

    def _check(
        self, model: AugmentedSCG, blocked: tuple[str, ...], analyser: Analyser, seq: int, t: float
    ) -> None:
        self.blocked = blocked
        sunk = model.with_sinks(blocked) if blocked else model
        self.point = CheckPoint(seq, t, analyser.check(sunk))

    def sunk(self) -> AugmentedSCG | None:
        """The twin's SCG of the controller with the blocked situations as sinks."""
        if self.model is None:
            return None
        return self.model.with_sinks(self.blocked) if self.blocked else self.model


class WorldChange:
    """When the twin's world differs from the one the controller in force was chosen in.

    The first reading (after ``settle_s`` seconds of observation: a world seen for a moment
    is noise) is the world the deployment starts in, taken as the one its controller was
    chosen for; the twin's estimate of how it sets its simulator there is the reference, so
    the estimator's own bias is not a change. The world is read again only once its means have
    moved by ``shift`` since the last reading (the estimate may simulate reference runs, so it
    is not asked at every check).

    Args:
        source: The twin (the world seen, and its key).
        shift: The fraction a world quantity must move by to be read again.
        settle_s: Seconds of observation before the first reading.
    """

    def __init__(self, source: CandidateSource, shift: float, settle_s: float) -> None:
        self.source = source
        self.shift = shift
        self.settle_s = settle_s
        self.key: tuple[str, ...] | None = None  # the world chosen in (None: not read yet)
        self.read: dict[str, float] | None = None  # the world when last read
        self.start: float | None = None
        self.readings = 0

    def changed(self, t: float) -> tuple[str, ...] | None:
        """The key of the world now if it differs from the one chosen in, else None."""
        self.start = t if self.start is None else min(self.start, t)
        if t - self.start < self.settle_s:
            return None
        world = self.source.world()
        if world is None:
            return None
        if self.read is not None and not world_moved(world, self.read, self.shift):
            return None
        key = self.source.world_key()
        if key is None:
            return None
        self.read = dict(world)
        self.readings += 1
        if self.key is None:  # the world the deployment starts in
            self.key = key
            return None
        return None if key == self.key else key

    def chosen(self, key: tuple[str, ...] | None = None) -> None:
        """The controller in force was chosen in world ``key`` (None: the world now)."""
        found = self.source.world_key() if key is None else key
        if found is not None:
            self.key = found
