"""Campaigns: R independent deployments, seeded, one JSON each, resumable from the run folder."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, get_args

from save_odd.errors import ExperimentError
from save_odd.experiments.executor import Executor, run_tasks
from save_odd.runtime import SelectionMethod, SelectionRank
from save_odd.runtime.config import MAX_TWIN_EPISODES

__all__ = [
    "ARMS",
    "CAMPAIGN_FILE",
    "LOCK_FILE",
    "REPLICATES_DIR",
    "CampaignSpec",
    "ReplicateTask",
    "arm_names",
    "bound_defaults",
    "campaign_id",
    "folder_lock",
    "load_replicates",
    "replicate_problem",
    "replicate_seed",
    "run_campaigns",
    "run_replicate",
]

CAMPAIGN_FILE = "campaign.json"
"""The campaign's specification in its run folder (a restart must match it)."""

REPLICATES_DIR = "replicates"
"""Sub-folder of the run folder with one ``rNNNNN.json`` per finished replicate."""

LOCK_FILE = ".campaign.lock"
"""File of the run folder locked (``flock``) while a campaign runs in it; it holds the
process id of the campaign that has it. The lock goes with the process, however it ends."""

ARMS = ("baseline", "cautious", "save")
"""A campaign's arms: the design-time controller never adapted, the most cautious safe design
of the portfolio never adapted (:func:`~save_odd.domain.deploy.cautious_design`), and SAVE."""


def replicate_seed(seed: int, index: int) -> int:
    """The simulation seed of replicate ``index`` of a campaign seeded ``seed``.

    Drawn from ``numpy.random.SeedSequence(seed, spawn_key=(index,))``: the seeds of
    different replicates (and campaigns) are independent streams, not ``seed + index``.

    >>> replicate_seed(0, 0) == replicate_seed(0, 0) != replicate_seed(0, 1)
    True
    """
    from save_odd.domain.defaults import stream_seed

    return stream_seed(seed, index)


@dataclass(frozen=True)
class CampaignSpec:
    """What every replicate of a campaign runs (picklable; saved as ``campaign.json``).

    Attributes:
        scenario: The deployment scenario file.
        designs: The ``save-odd design`` folder of the pre-deployment portfolio.
        ships: Ship-episodes per replicate (one fleet sharing one knowledge base).
        seed: Campaign seed; replicate ``r`` simulates with :func:`replicate_seed`.
        steps: Steps per episode (None: the scenario's horizon).
        perturbations: ``NAME:FACTOR@TIME`` added to the scenario's.
        drop: Names of the scenario's perturbations left out (a sweep replaces one).
        mitigations: SAVE's mitigations: the first is the ``save`` arm, each other one an arm
            ``save-NAME``; the baseline runs on the same seeds.
        properties: Requirements (empty: the scenario's, else the domain's).
        forgetting: The loop's forgetting factor (None: the default).
        max_sinks: Most situations blocked (None: the default).
        lookahead_s: How far ahead the blocked-situation check predicts (None: the domain's).
        arms: Which of :data:`ARMS` run (``save`` brings the ``save-NAME`` arms).
        selection: SAVE's selection method (``point``, ``robust``, ``twin``; None: the
            domain's default, :func:`~save_odd.domain.deploy.deploy_selection`).
        half_life_s: Half-life of SAVE's evidence in seconds (0: forget per transition;
            None: the deployment's default, :data:`~save_odd.domain.deploy.DEPLOY_HALF_LIFE_S`).
        rank: How SAVE ranks admissible candidates (``escape``, ``risk``; None: the
            deployment's default, :data:`~save_odd.domain.deploy.DEPLOY_RANK`).
        twin_episodes: Episodes the twin simulates per candidate and world (None: the
            runtime's default, :attr:`~save_odd.runtime.RuntimeConfig.twin_episodes`).
    """

    scenario: str
    designs: str
    ships: int
    seed: int = 0
    steps: int | None = None
    perturbations: tuple[str, ...] = ()
    drop: tuple[str, ...] = ()
    mitigations: tuple[str, ...] = ("slow-down",)
    properties: tuple[str, ...] = ()
    forgetting: float | None = None
    max_sinks: int | None = None
    lookahead_s: float | None = None
    arms: tuple[str, ...] = ARMS
    selection: str | None = None
    half_life_s: float | None = None
    rank: str | None = None
    twin_episodes: int | None = None
    extra: dict[str, Any] = field(default_factory=dict, compare=False)
    """Labels saved with the campaign (e.g. a sweep's strength); not compared on restart."""

    def __post_init__(self) -> None:
        if self.ships < 1:
            raise ExperimentError(f"ships per replicate must be >= 1, got {self.ships}")
        if not self.mitigations:
            raise ExperimentError("a campaign needs at least one mitigation for SAVE")
        unknown = [a for a in self.arms if a not in ARMS]
        if unknown or not self.arms:
            raise ExperimentError(
                f"arms must be among {', '.join(ARMS)}, got {', '.join(self.arms) or 'none'}"
            )
        n = self.twin_episodes
        if n is not None and (
            not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_TWIN_EPISODES
        ):
            raise ExperimentError(
                f"twin episodes must be a whole number from 1 to {MAX_TWIN_EPISODES}, got {n!r}"
            )
        for name, allowed in (("selection", SelectionMethod), ("rank", SelectionRank)):
            value, choices = getattr(self, name), get_args(allowed)
            if value is not None and value not in choices:
                raise ExperimentError(f"{name} must be one of {', '.join(choices)}, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``campaign.json``)."""
        data = asdict(self)
        for k, v in data.items():
            if isinstance(v, tuple):
                data[k] = list(v)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "campaign") -> CampaignSpec:
        """Read the JSON form back.

        Raises:
            ExperimentError: A field is missing or unknown.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ExperimentError(f"{where}: unknown field {unknown[0]!r}")
        try:
            values: dict[str, Any] = {
                k: tuple(v) if isinstance(v, list) else v for k, v in data.items()
            }
            return cls(**values)
        except TypeError as exc:
            raise ExperimentError(f"{where}: {exc}") from None

    def arm_names(self) -> tuple[str, ...]:
        """Arm names: the chosen :data:`ARMS`, ``save-NAME`` for each further mitigation."""
        return arm_names(self.mitigations, self.arms)


def arm_names(mitigations: Sequence[str], arms: Sequence[str] = ARMS) -> tuple[str, ...]:
    """The arms run, in :data:`ARMS` order, ``save-NAME`` for each further mitigation.

    >>> arm_names(["slow-down", "starboard"])
    ('baseline', 'cautious', 'save', 'save-starboard')
    >>> arm_names(["slow-down"], ["save", "baseline"])
    ('baseline', 'save')
    """
    fixed = tuple(a for a in ARMS if a in arms)
    more = tuple(f"save-{m}" for m in mitigations[1:]) if "save" in arms else ()
    return (*fixed, *more)


@dataclass(frozen=True)
class ReplicateTask:
    """One replicate of one campaign: what a worker needs (picklable)."""

    spec: CampaignSpec
    index: int


_ARM_KEYS = (
    "f1",
    "f2",
    "violations",
    "adaptations",
    "mitigation_steps",
    "controller_switches",
    "first_adaptation_s",
    "failures_after_adaptation",
    "progress",
    "sinks",
    "in_force",
)
_ARM_COUNTS = tuple(
    k for k in _ARM_KEYS if k not in ("first_adaptation_s", "progress", "sinks", "in_force")
)
"""The arm keys that count (whole numbers >= 0); the others are checked for their own kind."""


def run_replicate(task: ReplicateTask) -> dict[str, Any]:
    """Run one independent deployment (its own knowledge bases, in a temporary folder).

    Returns:
        ``{"campaign" (:func:`campaign_id`), "index", "seed", "ships", "steps", "ship_hours",
        "arms": {arm: {"f1", "f2", "failures", ...}}, "wall_s"}``; the baseline comes from the
        first mitigation's run (every run simulates it on the same seed).
    """
    from save_odd.domain.defaults import lookahead_s
    from save_odd.domain.deploy import (
        ArmSetup,
        cautious_design,
        deploy_perturbations,
        load_portfolio,
        run_deploy,
    )
    from save_odd.domain.registry import read_domain_scenario

    spec = task.spec
    started = time.perf_counter()
    domain, sc = read_domain_scenario(Path(spec.scenario))
    if spec.drop:
        sc = sc.without_perturbations(spec.drop)
    portfolio = load_portfolio(domain, spec.designs)
    config = _spec_config(spec, domain, sc)
    perts = deploy_perturbations(domain, sc, spec.perturbations)
    seed = replicate_seed(spec.seed, task.index)
    arms: dict[str, dict[str, Any]] = {}
    steps = sc.steps if spec.steps is None else spec.steps
    names = [f for f in domain.failure_names if f]
    cautious = cautious_design(portfolio, config.properties)
    wanted = spec.arm_names()
    save_arms = [a for a in wanted if a == "save" or a.startswith("save-")]
    look = lookahead_s(domain, spec.lookahead_s)  # an arm never adapted: its own mitigation
    alone = ArmSetup(spec.ships, seed, steps, tuple(perts), config, look, domain.default_mitigation)
    with tempfile.TemporaryDirectory(prefix="save-odd-replicate-") as tmp:
        if "cautious" in wanted:
            fixed = replace(portfolio, initial=cautious)
            arms["cautious"] = _fixed_arm(domain, sc, fixed, alone, Path(tmp) / "cautious", names)
        for name, mitigation in zip(save_arms, spec.mitigations, strict=False):
            result = run_deploy(
                domain,
                sc,
                portfolio,
                Path(tmp) / mitigation,
                seeds=spec.ships,
                seed=seed,
                steps=steps,
                perturbations=perts,
                config=config,
                lookahead_s=spec.lookahead_s,
                mitigation=mitigation,
            )
            m = result.metrics
            if "baseline" in wanted and "baseline" not in arms:
                arms["baseline"] = _arm(m["baseline"], names)
            arms[name] = _arm(m["save"], names)
        if "baseline" in wanted and "baseline" not in arms:
            arms["baseline"] = _fixed_arm(
                domain, sc, portfolio, alone, Path(tmp) / "baseline", names
            )
    return {
        "campaign": campaign_id(spec),
        "index": task.index,
        "seed": seed,
        "ships": spec.ships,
        "steps": steps,
        "ship_hours": spec.ships * steps * sc.time_step_s / 3600.0,
        "perturbations": [p.spec() for p in perts],
        "initial_controller": portfolio.initial,
        "cautious_controller": cautious,
        "arms": {a: arms[a] for a in wanted},
        "wall_s": round(time.perf_counter() - started, 3),
    }


def bound_defaults(spec: CampaignSpec, domain: Any) -> CampaignSpec:
    """``spec`` with the loop options it leaves None set to today's deployment defaults.

    Selection (the domain's), rank, evidence half-life and twin episodes: bound so, they are
    in :func:`campaign_id`, in ``campaign.json`` and in every replicate, and a folder made
    under one default is never resumed under another (the campaign refuses in one line).
    """
    from save_odd.domain.deploy import DEPLOY_HALF_LIFE_S, DEPLOY_RANK, deploy_selection
    from save_odd.runtime.config import RuntimeConfig

    episodes = RuntimeConfig.model_fields["twin_episodes"].default
    return replace(
        spec,
        selection=deploy_selection(domain, spec.selection),
        rank=spec.rank or DEPLOY_RANK,
        half_life_s=DEPLOY_HALF_LIFE_S if spec.half_life_s is None else spec.half_life_s,
        twin_episodes=episodes if spec.twin_episodes is None else spec.twin_episodes,
    )


def _spec_config(spec: CampaignSpec, domain: Any, scenario: Any) -> Any:
    """The SAVE arm's runtime configuration: ``spec``'s options over the deployment's defaults.

    :func:`~save_odd.domain.deploy.deploy_config` with what ``spec`` leaves None defaulted
    (:func:`bound_defaults`).
    """
    from save_odd.domain.deploy import deploy_config

    bound = bound_defaults(spec, domain)
    half_life = float(bound.half_life_s or 0.0)
    return deploy_config(
        domain,
        scenario,
        properties=list(spec.properties) or None,
        forgetting=spec.forgetting,
        max_sinks=spec.max_sinks,
        half_life_s=half_life if half_life > 0 else None,
        selection=bound.selection,  # type: ignore[arg-type]
        rank=bound.rank,  # type: ignore[arg-type]
        twin_episodes=bound.twin_episodes,
    )


def _fixed_arm(
    domain: Any,
    scenario: Any,
    portfolio: Any,
    setup: Any,
    knowledge: Path,
    failure_names: Sequence[str],
) -> dict[str, Any]:
    """An arm never adapted: ``portfolio``'s initial controller, monitored only."""
    from save_odd.domain.deploy import run_arm
    from save_odd.odd import ODD

    odd = ODD.from_yaml(scenario.odd_path())
    result = run_arm(
        domain,
        scenario,
        portfolio,
        odd,
        setup,
        adapt=False,
        knowledge=knowledge.with_suffix(".sqlite"),
    )
    return _arm(result.summary(), failure_names)


def _arm(summary: dict[str, Any], failure_names: Sequence[str]) -> dict[str, Any]:
    arm = {k: summary.get(k) for k in (*failure_names, *_ARM_KEYS) if k in summary}
    arm["failures"] = sum(int(summary[f]) for f in failure_names)
    return arm


def _replicate_path(out: Path, index: int) -> Path:
    return out / REPLICATES_DIR / f"r{index:05d}.json"


_LATER_FIELDS = frozenset({"twin_episodes"})
"""Spec fields added after campaigns were run: left out of :func:`campaign_id` when None, so
a campaign that predates them keeps its id (and its replicates)."""


def campaign_id(spec: CampaignSpec) -> str:
    """A short hash of everything a replicate's result depends on (the spec, less ``extra``).

    Every replicate file carries it, so a folder's replicates are only reused by the
    campaign that made them, even after ``campaign.json`` is removed or replaced.

    >>> a = CampaignSpec("s.yaml", "d", ships=2)
    >>> campaign_id(a) == campaign_id(CampaignSpec("s.yaml", "d", ships=2, extra={"x": 1}))
    True
    >>> campaign_id(a) == campaign_id(CampaignSpec("s.yaml", "d", ships=3))
    False
    """
    data = {
        k: v
        for k, v in spec.to_dict().items()
        if k != "extra" and not (k in _LATER_FIELDS and v is None)
    }
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


_HELD: set[Path] = set()
"""Run folders whose lock this process holds (a nested :func:`folder_lock` is a no-op)."""


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold the run folder's :data:`LOCK_FILE` for as long as the ``with`` block runs.

    Re-entrant within a process; the lock is released when the block ends or the process
    dies (``flock``), so a killed campaign leaves no stale lock.

    Raises:
        ExperimentError: Another process holds it (one line naming the folder and that
            process): two campaigns never write one folder at once.
    """
    import fcntl

    key = Path(os.path.realpath(out))
    if key in _HELD:  # this process holds it already (the CLI locks before making designs)
        yield
        return
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise ExperimentError(f"{out}: cannot lock the run folder ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
            raise ExperimentError(
                f"{out}: another campaign (process {holder}) is running in this run folder; "
                "wait for it to finish or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        _HELD.add(key)
        try:
            yield
        finally:
            _HELD.discard(key)
    finally:
        os.close(fd)


def _count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def replicate_problem(data: Any, spec: CampaignSpec, index: int) -> str | None:
    """Why a replicate file's content is not replicate ``index`` of ``spec`` (None: it is).

    Checked: the campaign id, index, seed, ships and steps; every arm of the campaign and
    no other; failure counts that are whole numbers >= 0 and add up; finite ship-hours.
    """
    if not isinstance(data, dict):
        return f"expected an object, got {type(data).__name__}"
    expected = {
        "campaign": campaign_id(spec),
        "index": index,
        "seed": replicate_seed(spec.seed, index),
        "ships": spec.ships,
    }
    if spec.steps is not None:
        expected["steps"] = spec.steps
    for key, value in expected.items():
        got = data.get(key)
        if got != value or isinstance(got, bool):
            return f"{key} is {got!r}, not {value!r} (another campaign's or damaged)"
    if not (_count(data.get("steps")) and data["steps"] >= 1):
        return f"steps is {data.get('steps')!r}, not a whole number >= 1"
    hours = data.get("ship_hours")
    if not (isinstance(hours, int | float) and not isinstance(hours, bool)):
        return f"ship_hours is {hours!r}, not a number"
    if not (math.isfinite(hours) and hours >= 0):
        return f"ship_hours is {hours!r}, not a finite number >= 0"
    perts = data.get("perturbations", [])
    if not (isinstance(perts, list) and all(isinstance(p, str) for p in perts)):
        return "perturbations is not a list of text"
    arms = data.get("arms")
    if not isinstance(arms, dict) or set(arms) != set(spec.arm_names()):
        names = sorted(arms) if isinstance(arms, dict) else arms
        return f"arms are {names!r}, not {sorted(spec.arm_names())!r}"
    for name, arm in arms.items():
        if not isinstance(arm, dict):
            return f"arms.{name} is not an object"
        for key in ("f1", "f2", "failures"):
            if not _count(arm.get(key)):
                return f"arms.{name}.{key} is {arm.get(key)!r}, not a count >= 0"
        for key in _ARM_COUNTS:
            if arm.get(key) is not None and not _count(arm[key]):
                return f"arms.{name}.{key} is {arm[key]!r}, not a count >= 0"
        for key, low in (("first_adaptation_s", 0.0), ("progress", -math.inf)):
            v = arm.get(key)
            if v is not None and not (
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and math.isfinite(v)
                and v >= low
            ):
                return f"arms.{name}.{key} is {v!r}, not a finite number >= {low:g}"
        if arm.get("sinks") is not None and not isinstance(arm["sinks"], dict):
            return f"arms.{name}.sinks is not an object"
        problem = _in_force_problem(arm.get("in_force"))
        if problem is not None:
            return f"arms.{name}.in_force{problem}"
        failures = sum(v for k, v in arm.items() if k[:1] == "f" and k[1:].isdigit())
        if arm["failures"] != failures:
            return f"arms.{name}.failures is {arm['failures']}, not the sum {failures}"
    return None


def _in_force_problem(record: Any) -> str | None:
    """What is wrong with an arm's ``in_force`` record (None: nothing).

    Absent, or steps and failures per controller, whole numbers >= 0.
    """
    if record is None:
        return None
    if not isinstance(record, dict):
        return " is not an object"
    for controller, row in record.items():
        if not isinstance(row, dict) or set(row) != {"steps", "failures"}:
            return f".{controller} is not {{steps, failures}}"
        for key in ("steps", "failures"):
            if not _count(row[key]):
                return f".{controller}.{key} is {row[key]!r}, not a count >= 0"
    return None


def _prepare(spec: CampaignSpec, out: Path) -> None:
    """Create the run folder, or check that it holds this campaign."""
    from save_odd.io.atomic import atomic_outputs

    path = out / CAMPAIGN_FILE
    mine = spec.to_dict()
    if path.exists():
        from save_odd.io.json_input import read_json_file

        try:
            theirs = read_json_file(path, what="campaign file", error=ExperimentError)
        except ExperimentError as exc:
            detail = str(exc).removeprefix(str(path)).lstrip(":, ")
            raise ExperimentError(f"{path}: unreadable campaign file ({detail})") from None
        if not isinstance(theirs, dict):
            raise ExperimentError(f"{path}: not a campaign file")
        for key, value in mine.items():
            if key != "extra" and theirs.get(key) != value:
                raise ExperimentError(
                    f"{path}: this run folder holds another campaign ({key} is "
                    f"{theirs.get(key)!r}, not {value!r}); use another --out"
                )
        return
    with atomic_outputs() as outputs:
        outputs.file(path, parents=True).write_text(
            json.dumps(mine, indent=2) + "\n", encoding="utf-8"
        )


def load_replicates(spec: CampaignSpec, out: Path, replicates: int) -> dict[int, dict[str, Any]]:
    """The finished replicates of ``out`` among the first ``replicates`` (by index).

    A file that cannot be read (not a regular file, too large, too deep, not JSON), was made
    by another campaign (:func:`campaign_id`) or fails :func:`replicate_problem` counts as
    not finished: it is run again and its file replaced.
    """
    from save_odd.io.json_input import read_json_file

    found: dict[int, dict[str, Any]] = {}
    for r in range(replicates):
        path = _replicate_path(out, r)
        if not path.exists() and not path.is_symlink():
            continue
        try:
            data = read_json_file(path, what="replicate file", error=ExperimentError)
        except ExperimentError:
            continue
        if replicate_problem(data, spec, r) is None:
            found[r] = data
    return found


def _write_replicate(out: Path, data: dict[str, Any]) -> None:
    from save_odd.io.atomic import atomic_outputs

    path = _replicate_path(out, int(data["index"]))
    if path.is_symlink() or (path.exists() and not path.is_file()):
        path.unlink() if not path.is_dir() else path.rmdir()  # a damaged entry: replaced
    with atomic_outputs() as outputs:
        outputs.file(_replicate_path(out, int(data["index"])), parents=True).write_text(
            json.dumps(data, indent=2) + "\n", encoding="utf-8"
        )


def run_campaigns(
    campaigns: Sequence[tuple[CampaignSpec, Path]],
    replicates: int,
    *,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[list[dict[str, Any]]]:
    """Run ``replicates`` replicates of each campaign, skipping those already in its folder.

    Every pending replicate of every campaign goes to ``executor`` at once; each result is
    written (atomically) to its folder as it comes back, so a killed run resumes where it
    stopped and no replicate is run or counted twice.

    Args:
        campaigns: ``(specification, run folder)`` pairs.
        replicates: Replicates per campaign (indices ``0 .. replicates - 1``).
        executor: Where the replicates run (default: in process).
        progress: Called with ``(replicates done, replicates)``, finished ones included.

    Returns:
        Per campaign, its replicates sorted by index (the same whatever the executor).

    Raises:
        ExperimentError: A folder holds another campaign, another process runs a campaign
            in it (each folder is locked, :func:`folder_lock`), or ``replicates < 1``.
    """
    if replicates < 1:
        raise ExperimentError(f"replicates must be >= 1, got {replicates}")
    with contextlib.ExitStack() as locks:
        for out in dict.fromkeys(Path(out) for _, out in campaigns):
            locks.enter_context(folder_lock(out))
        return _run_locked(campaigns, replicates, executor, progress)


def _run_locked(
    campaigns: Sequence[tuple[CampaignSpec, Path]],
    replicates: int,
    executor: Executor | None,
    progress: Callable[[int, int], None] | None,
) -> list[list[dict[str, Any]]]:
    done: list[dict[int, dict[str, Any]]] = []
    tasks: list[ReplicateTask] = []
    folders: list[Path] = []
    for spec, out in campaigns:
        _prepare(spec, out)
        found = load_replicates(spec, out, replicates)
        done.append(found)
        for r in range(replicates):
            if r not in found:
                tasks.append(ReplicateTask(spec, r))
                folders.append(out)
    total = replicates * len(campaigns)
    already = total - len(tasks)
    if progress is not None:
        progress(already, total)

    def save(i: int, data: dict[str, Any]) -> None:
        _write_replicate(folders[i], data)

    results = run_tasks(
        run_replicate,
        tasks,
        executor=executor,
        on_result=save,
        progress=None if progress is None else lambda n, _: progress(already + n, total),
    )
    for task, data in zip(tasks, results, strict=True):
        k = next(i for i, (spec, _) in enumerate(campaigns) if spec is task.spec)
        done[k][task.index] = data
    return [[found[r] for r in sorted(found)] for found in done]
