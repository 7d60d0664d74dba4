"""The calibrated twin (issue 23 b): every candidate re-estimated in the world the Monitor saw.

The deployment accumulates each step's :attr:`FleetStep.world` (quantities of the world the
ODD does not classify: other vessels' speeds, densities, compliance...), the domain turns
their means into perturbations of its simulator (``world_perturbations``), and the twin
simulates each candidate design in that world (seeded, a bounded number of episodes and
steps), counts its transitions as the loop counts them, and estimates its SCG with the
loop's own estimator. Plan gets these through :class:`~save_odd.runtime.plan.CandidateSource`
(:meth:`Twin.candidates`), judging every candidate, the one in force included, on the same
evidence of the current world. Results are cached per (design, rounded world).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import Design, Domain, DomainScenario, FleetStep, Perturbation
from save_odd.io.perturbation import PerturbationRecord
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG
from save_odd.scg.model import Counts

__all__ = [
    "WORLD_DIGITS",
    "ReferenceCache",
    "RegimeReferences",
    "Twin",
    "WorldMeans",
    "WorldModel",
    "finite_value",
    "regime_perturbations",
    "twin_counts",
    "world_means",
]

T = TypeVar("T")
R = TypeVar("R", bound=PerturbationRecord)

_MAX_WORLDS = 4096
"""Rounded worlds whose perturbations a twin keeps (then it forgets them all)."""
WORLD_DIGITS = 2
"""Significant digits a world's means are rounded to: worlds that round alike share a twin."""


def world_means(
    worlds: Iterable[Mapping[str, NDArray[Any]]], quantities: Sequence[str]
) -> dict[str, float]:
    """Each quantity's mean over every step and episode of ``worlds``, NaNs ignored.

    A domain's reference runs use it to calibrate its twin (NaN: never measured).

    >>> world_means([{"v": np.array([1.0, np.nan])}, {"v": np.array([3.0, np.nan])}], ["v"])
    {'v': 2.0}
    """
    sums = dict.fromkeys(quantities, 0.0)
    counts = dict.fromkeys(quantities, 0)
    for world in worlds:
        for k in quantities:
            v = np.asarray(world[k], dtype=np.float64)
            ok = np.isfinite(v)
            sums[k] += float(v[ok].sum())
            counts[k] += int(ok.sum())
    return {k: sums[k] / counts[k] if counts[k] else math.nan for k in quantities}


def finite_value(world: Mapping[str, float], name: str) -> float | None:
    """``world[name]`` as a float, or None where it is missing or not finite (never measured).

    >>> finite_value({"v": 2}, "v"), finite_value({"v": math.nan}, "v"), finite_value({}, "v")
    (2.0, None, None)
    """
    value = world.get(name)
    if value is None:
        return None
    f = float(value)
    return f if math.isfinite(f) else None


class ReferenceCache:
    """A domain's reference runs (world means per key), each simulated once per process.

    A twin turns an observed world into perturbations by comparing it with the simulator's
    own world under known perturbations; those reference runs are seeded by the scenario, so
    one key always gives the same means and is kept (up to ``limit`` keys, then all are
    forgotten, so memory stays bounded).

    >>> cache = ReferenceCache(limit=2)
    >>> cache.get(("a",), lambda: {"v": 1.0}), cache.get(("a",), lambda: {"v": 9.0})
    ({'v': 1.0}, {'v': 1.0})
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._means: dict[tuple[Any, ...], dict[str, float]] = {}

    def get(
        self, key: tuple[Any, ...], simulate: Callable[[], Mapping[str, float]]
    ) -> dict[str, float]:
        """The means stored for ``key``, simulated by ``simulate()`` the first time (a copy)."""
        found = self._means.get(key)
        if found is None:
            if len(self._means) >= self.limit:
                self._means.clear()
            found = self._means[key] = dict(simulate())
        return dict(found)

    def reference(
        self,
        scenario: Any,
        perturbations: tuple[R, ...],
        run: Callable[[Any, tuple[R, ...]], Mapping[str, float]],
    ) -> dict[str, float]:
        """The means of ``run(scenario without its own perturbations, perturbations)``.

        Kept per (the scenario as JSON, each perturbation's name and factor):
        :meth:`RegimeReferences.world` is this on a domain's reference run (``scenario`` a
        pydantic scenario).
        """
        base = scenario.without_perturbations()
        key = (base.model_dump_json(), *((p.name, p.factor) for p in perturbations))
        return self.get(key, lambda: run(base, perturbations))


def regime_perturbations(
    make: Callable[[Any, float, float], T],
    names: tuple[str, str, str],
    speed: float | None,
    count: int,
    share: float,
    *,
    max_count: float,
    tolerance: float,
) -> tuple[T, ...]:
    """A twin's perturbations from t = 0: ``make(name, factor, 0.0)`` in the order of ``names``.

    Every domain's twin turns the same three knobs: a speed factor (the domain's own rule
    decides it; None: none), extra agents in range (at least one, at most ``max_count``) and
    the share of agents that break the rules (above ``tolerance``, at most 1).

    >>> regime_perturbations(lambda *a: a, ("fast", "more", "rude"), 1.234, 40, 0.05,
    ...                      max_count=30, tolerance=0.1)
    (('fast', 1.23, 0.0), ('more', 30.0, 0.0))
    """
    factors = (
        None if speed is None else round(speed, 2),
        float(min(count, max_count)) if count >= 1 else None,
        round(min(share, 1.0), 2) if share > tolerance else None,
    )
    return tuple(make(n, f, 0.0) for n, f in zip(names, factors, strict=True) if f is not None)


class RegimeReferences(Generic[R]):
    """A domain twin's three knobs as perturbations, and the reference runs under them.

    Every domain's twin estimates a speed factor, extra agents in range and a rule-breaking
    share against runs of its own simulator under known values of them: this holds what the
    domain decides (its perturbations' names, its speed rule, its reference run) once, so a
    twin asks only for :meth:`perturbations` and :meth:`world`.

    Args:
        make: The domain's perturbation class; the most extra agents is its count
            perturbation's own upper limit (``FACTORS``).
        names: The names of its speed, count and share perturbations, in that order.
        speed_factor: The domain's rule from an estimated speed ratio to a factor (None: none).
        run: One reference run: ``run(scenario without perturbations, perturbations)`` -> the
            world means.
        tolerance: A share at most this is no perturbation (:func:`regime_perturbations`).
        limit: Reference runs kept (:class:`ReferenceCache`).
    """

    def __init__(
        self,
        make: type[R],
        names: tuple[str, str, str],
        speed_factor: Callable[[float], float | None],
        run: Callable[[Any, tuple[R, ...]], Mapping[str, float]],
        *,
        tolerance: float,
        limit: int = 256,
    ) -> None:
        self.make, self.names, self.speed_factor, self.run = make, names, speed_factor, run
        most = make.FACTORS[names[1]].le
        self.max_count = math.inf if most is None else most
        self.tolerance = tolerance
        self.cache = ReferenceCache(limit=limit)

    def perturbations(self, speed: float, count: int, share: float) -> tuple[R, ...]:
        """The perturbations from t = 0 that set these knobs (:func:`regime_perturbations`)."""
        return regime_perturbations(
            self.make,
            self.names,
            self.speed_factor(speed),
            count,
            share,
            max_count=self.max_count,
            tolerance=self.tolerance,
        )

    def world(
        self, scenario: Any, *, speed: float = 1.0, count: int = 0, share: float = 0.0
    ) -> dict[str, float]:
        """The world means of the reference run with these knobs from t = 0 (NaN: never seen).

        Simulated once per process and key (:meth:`ReferenceCache.reference`).
        """
        return self.cache.reference(scenario, self.perturbations(speed, count, share), self.run)


@runtime_checkable
class WorldModel(Protocol):
    """What a domain supplies for the twin (INTERFACES.md: ``Domain.world_perturbations``)."""

    def world_perturbations(
        self, scenario: DomainScenario, world: Mapping[str, float]
    ) -> tuple[Perturbation, ...]:
        """Perturbations, all from t = 0, that set the scenario's simulator to ``world``."""
        ...


class WorldMeans:
    """Means of :attr:`FleetStep.world`'s quantities over what was seen, NaNs ignored.

    With a half-life, a value seen ``a`` seconds ago weighs ``0.5 ** (a / half_life_s)``, so
    the means follow a drifting world as the loop's evidence does.

    Args:
        half_life_s: Half-life of the weights (None: plain means).
    """

    def __init__(self, half_life_s: float | None = None) -> None:
        self.half_life_s = half_life_s
        self._sum: dict[str, float] = {}
        self._weight: dict[str, float] = {}
        self._t: float | None = None

    def observe(self, t: float, world: Mapping[str, NDArray[Any]]) -> None:
        """Take one step's quantities (one value per episode) seen at time ``t``."""
        if self._t is not None and self.half_life_s is not None and t > self._t:
            decay = math.exp2(-(t - self._t) / self.half_life_s)
            for k in self._sum:
                self._sum[k] *= decay
                self._weight[k] *= decay
        self._t = t if self._t is None else max(self._t, t)
        for name, values in world.items():
            x = np.asarray(values, dtype=np.float64).ravel()
            x = x[np.isfinite(x)]
            if x.size:
                self._sum[name] = self._sum.get(name, 0.0) + float(x.sum())
                self._weight[name] = self._weight.get(name, 0.0) + float(x.size)

    def means(self) -> dict[str, float]:
        """The weighted mean of each quantity seen (a quantity never seen: absent)."""
        return {k: self._sum[k] / w for k, w in sorted(self._weight.items()) if w > 0}


def _rounded(
    world: Mapping[str, float], digits: int = WORLD_DIGITS
) -> tuple[tuple[str, float], ...]:
    return tuple((k, float(f"{v:.{digits}g}")) for k, v in sorted(world.items()))


def twin_counts(
    domain: Domain,
    scenario: DomainScenario,
    design: Design,
    odd: ODD,
    *,
    episodes: int,
    steps: int,
    seed: int,
    perturbations: Sequence[Perturbation],
    n_states: int,
) -> Counts:
    """Transition counts of ``design`` simulated ``steps`` steps, counted as the loop counts.

    Per episode: ``previous -> current`` between two situations, ``current -> failure`` when
    a failure ends the step, after which (and after an out-of-ODD step) the chain restarts.
    """
    sim = domain.simulator(scenario, design, episodes, seed, list(perturbations))
    n_sit = len(odd.situations)
    failure_state = {k: n_sit + i for i, k in enumerate(odd.failures)}
    names = domain.failure_names
    counts = np.zeros((n_states, n_states), dtype=np.float64)
    prev = np.full(episodes, -1, dtype=np.int64)
    for _ in range(steps):
        obs: FleetStep = sim.step()
        cur = odd.classify_columns(
            {k: np.asarray(v) for k, v in obs.values.items() if k in domain.observations}
        ).index
        moved = (prev >= 0) & (cur >= 0)
        np.add.at(counts, (prev[moved], cur[moved]), 1.0)
        failed = np.asarray(obs.failure) > 0
        for e in np.flatnonzero(failed & (cur >= 0)):
            counts[cur[e], failure_state[names[int(obs.failure[e])]]] += 1.0
        prev = np.where(failed, -1, cur)
    return counts


class Twin:
    """A :class:`~save_odd.runtime.plan.CandidateSource`: candidates simulated in the world seen.

    Args:
        domain: The deployment's domain (it must supply ``world_perturbations``).
        scenario: The deployment scenario (its own perturbations are not used: the twin
            knows only the world the Monitor saw).
        designs: The candidate designs, by name.
        odd: The ODD.
        build: Estimates an SCG from counts, as the loop does
            (:func:`~save_odd.runtime.evidence.runtime_estimator`).
        n_states: States of the models.
        episodes: Episodes simulated per candidate and world.
        steps: Steps per episode, at most the scenario's horizon (None: the horizon).
        seed: Seed of every twin simulation (the same for all candidates: common numbers).
        half_life_s: Half-life of the world's means (None: plain means).
        simulate: Where the counts are made (default :func:`twin_counts`; the experiments'
            executor seam may put it elsewhere).
    """

    def __init__(
        self,
        domain: Domain,
        scenario: DomainScenario,
        designs: Mapping[str, Design],
        odd: ODD,
        build: Callable[[Counts], AugmentedSCG],
        *,
        n_states: int,
        episodes: int = 8,
        steps: int | None = None,
        seed: int = 0,
        half_life_s: float | None = None,
        simulate: Callable[..., Counts] = twin_counts,
    ) -> None:
        if not isinstance(domain, WorldModel):
            from save_odd.errors import ScenarioError

            raise ScenarioError(
                f"the {domain.name} domain has no world_perturbations: it cannot have a twin"
            )
        self.domain, self.scenario, self.designs, self.odd = domain, scenario, designs, odd
        self.build, self.n_states = build, n_states
        self.episodes, self.seed = episodes, seed
        self.steps = scenario.steps if steps is None else min(steps, scenario.steps)
        self.world_means = WorldMeans(half_life_s)
        self.simulate = simulate
        self.simulated = 0
        self._cache: dict[tuple[str, tuple[str, ...]], AugmentedSCG] = {}
        self._perturbations: dict[tuple[tuple[str, float], ...], tuple[Perturbation, ...]] = {}

    def observe(self, t: float, step: FleetStep) -> None:
        """Take what the Monitor saw in one step (its :attr:`FleetStep.world`)."""
        world = getattr(step, "world", None)
        if world:
            self.world_means.observe(t, world)

    def world(self) -> dict[str, float] | None:
        """The means of the world seen (None before any world quantity)."""
        return self.world_means.means() or None

    def world_key(self) -> tuple[str, ...] | None:
        """The perturbations' specs the world seen sets the simulator to (None: none seen).

        ``()``: the simulator unperturbed; candidates of worlds with one key are the same SCGs.
        """
        means = self.world_means.means()
        if not means:
            return None
        return tuple(p.spec() for p in self._world_perturbations(_rounded(means)))

    def candidates(self) -> Mapping[str, AugmentedSCG] | None:
        """Every candidate's SCG in the world seen (None before any world quantity)."""
        means = self.world_means.means()
        if not means:
            return None
        key = _rounded(means)
        return {name: self._in_world(name, key) for name in self.designs}

    def candidate(self, name: str) -> AugmentedSCG | None:
        """Design ``name``'s SCG in the world seen (None before any world quantity).

        Simulated once per design and perturbations: worlds that round alike
        (:data:`WORLD_DIGITS`) share their perturbations, and worlds whose perturbations are
        the same share the simulation (the simulator sees nothing else of the world).
        """
        means = self.world_means.means()
        return None if not means else self._in_world(name, _rounded(means))

    def _world_perturbations(self, key: tuple[tuple[str, float], ...]) -> tuple[Perturbation, ...]:
        """The perturbations of the rounded world ``key`` (estimated once, then cached)."""
        perts = self._perturbations.get(key)
        if perts is None:
            assert isinstance(self.domain, WorldModel)
            perts = tuple(self.domain.world_perturbations(self.scenario, dict(key)))
            if len(self._perturbations) >= _MAX_WORLDS:
                self._perturbations.clear()
            self._perturbations[key] = perts
        return perts

    def _in_world(self, name: str, key: tuple[tuple[str, float], ...]) -> AugmentedSCG:
        """Design ``name``'s SCG in the rounded world ``key`` (simulated once, then cached)."""
        perts = self._world_perturbations(key)
        specs = tuple(p.spec() for p in perts)
        found = self._cache.get((name, specs))
        if found is None:
            counts = self.simulate(
                self.domain,
                self.scenario,
                self.designs[name],
                self.odd,
                episodes=self.episodes,
                steps=self.steps,
                seed=self.seed,
                perturbations=perts,
                n_states=self.n_states,
            )
            found = self.build(counts)
            self._cache[(name, specs)] = found
            self.simulated += 1
        return found
