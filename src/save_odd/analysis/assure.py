"""An assurance case from a verification: a GSN argument in the YAML form gsn2x reads.

The argument: the top goal (every situation of the ODD meets every requirement) in the context
of the ODD, the model and its estimator, and the confidence of the robust check; one goal per
requirement, decomposed by a strategy over the situations; one goal per (requirement,
situation). A situation's goal is supported by a solution that points at the check result
(its value, the bound, the robust interval) only when the evidence supports it. A goal is
left *undeveloped* (never solved) when the situation fails the requirement (class
``failed``), was never visited (``never_visited``), rests on its prior more than on data
(``prior_dominated``) or is undecided within the intervals (``undecided``, with the data still
needed). After synthesis the blocked situations are the argument's strategy: each has a goal
that it is blocked, supported by the synthesis result, and the requirement goals are argued
on the model with them blocked.

Element ids follow gsn2x's prefixes (``G`` goal, ``S`` strategy, ``Sn`` solution, ``C``
context); every element has ``text``, and ``supportedBy`` / ``inContextOf`` / ``undeveloped``
/ ``url`` / ``classes`` as gsn2x documents them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from save_odd.analysis.data_needed import DataNeeded
    from save_odd.analysis.synthesis import SynthesisResult
    from save_odd.engine.check import CheckResult
    from save_odd.engine.robust import RobustResult
    from save_odd.scg import AugmentedSCG

__all__ = ["GOAL_CLASSES", "AssuranceCase", "assurance_case", "case_problems"]

GOAL_CLASSES = ("solved", "failed", "never_visited", "prior_dominated", "undecided", "blocked")
"""The status of a situation's goal, written as its gsn2x ``classes``."""
_PREFIX = {"Goal": "G", "Strategy": "S", "Solution": "Sn", "Context": "C"}


@dataclass(frozen=True)
class AssuranceCase:
    """A GSN argument: element id -> attributes, in the order written.

    Attributes:
        elements: gsn2x elements (``text``, ``supportedBy``, ``inContextOf``, ``undeveloped``,
            ``url``, ``classes``).
        status: (requirement, situation) -> one of :data:`GOAL_CLASSES`.
    """

    elements: Mapping[str, Mapping[str, Any]]
    status: Mapping[tuple[str, str], str] = field(default_factory=dict)

    def counts(self) -> dict[str, dict[str, int]]:
        """Per requirement, how many situation goals have each status."""
        out: dict[str, dict[str, int]] = {}
        for (req, _), status in self.status.items():
            row = out.setdefault(req, dict.fromkeys(GOAL_CLASSES, 0))
            row[status] += 1
        return out

    def to_yaml(self) -> str:
        """The case as gsn2x YAML."""
        import yaml

        head = (
            "# GSN assurance case written by save-odd assure (gsn2x YAML: "
            "gsn2x case.gsn.yaml renders it)\n"
        )
        plain = {k: dict(v) for k, v in self.elements.items()}
        return head + yaml.safe_dump(plain, sort_keys=False, allow_unicode=True, width=100)


def _ident(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", text)


def _fmt(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:.6g}"


def assurance_case(
    scg: AugmentedSCG,
    result: CheckResult,
    *,
    robust: RobustResult | None = None,
    needed: DataNeeded | None = None,
    synthesis: SynthesisResult | None = None,
    evidence: str = "check.json",
    report: str | None = None,
    model_name: str = "the model",
) -> AssuranceCase:
    """Build the GSN argument of one verification (see the module docstring).

    Args:
        scg: The model checked (with synthesis: the model before it, ``synthesis.source``).
        result: The point check (with synthesis: on the model with the sinks,
            ``synthesis.final``).
        robust: The robust check at a confidence, if made: its worst case decides.
        needed: Data still needed per (situation, property), if computed.
        synthesis: The synthesis result, whose sinks become the argument's strategy.
        evidence: The file the solutions point at (the check result, JSON).
        report: The HTML report whose ``#assurance`` section shows the case, if any.
        model_name: How the context names the model (its file).

    Returns:
        The case.
    """
    elements = _context(scg, result, robust, evidence, model_name)
    blocked = tuple(synthesis.sinks) if synthesis is not None else tuple(scg.sinks)
    top = "S_synthesis" if synthesis is not None else "S_requirements"
    elements["G_top"]["supportedBy"] = [top]
    if synthesis is not None:
        elements["S_synthesis"], elements["C_synthesis"] = _synthesis(synthesis, evidence)
    elements["S_requirements"] = {
        "text": "Argument over each requirement (PCTL property) in turn",
        "supportedBy": [],
    }
    if synthesis is not None:
        _blocked_goals(elements, blocked, evidence)
    prior = set(scg.prior_dominated) if scg.counts is not None else set()
    unseen = set(scg.unseen)
    odd = scg.odd
    names = result.names
    if (
        odd is not None
        and odd.n_situations == len(result.situations)
        and names == result.situations
    ):
        names = odd.situation_names()
    status: dict[tuple[str, str], str] = {}
    for j, prop in enumerate(result.properties):
        req = f"p{j + 1}"
        goal = f"G_{req}"
        elements["S_requirements"]["supportedBy"].append(goal)
        elements[goal] = {
            "text": f"Requirement {req}: {prop} holds from every situation",
            "supportedBy": [f"S_{req}"],
        }
        elements[f"S_{req}"] = {
            "text": f"Argument over the situations of the ODD for {req}",
            "inContextOf": ["C_odd"],
            "supportedBy": [],
        }
        for i, sid in enumerate(result.situations):
            kind = _status(i, j, sid, result, robust, needed, prior, unseen, blocked)
            status[(req, sid)] = kind
            g = f"G_{req}_{_ident(sid)}"
            elements[f"S_{req}"]["supportedBy"].append(g)
            name = names[i] if names[i] != sid else ""
            facts = _facts(i, j, prop, result, robust, needed)
            _situation_goal(elements, g, req, i, sid, name, kind, facts, evidence)
    if report is not None:
        elements["C_model"]["text"] += f"; report: {report}#assurance"
    return AssuranceCase(elements=elements, status=status)


def _context(
    scg: AugmentedSCG,
    result: CheckResult,
    robust: RobustResult | None,
    evidence: str,
    model_name: str,
) -> dict[str, dict[str, Any]]:
    """The top goal and its context: the ODD, the model, the estimator, the confidence."""
    elements: dict[str, dict[str, Any]] = {}
    odd = scg.odd
    context = ["C_odd", "C_model", "C_estimator"]
    grid = (
        f"ODD {odd.name!r}: {odd.n_situations} situations over {', '.join(odd.attribute_names)}"
        if odd is not None
        else f"the {scg.n_situations} situations of {model_name} (no ODD attached)"
    )
    estimator = scg.estimator
    elements["G_top"] = {
        "text": f"The system meets every requirement in every situation of {grid.split(':')[0]}",
        "inContextOf": context,
    }
    elements["C_odd"] = {"text": f"Operational design domain: {grid}"}
    elements["C_model"] = {
        "text": f"Augmented SCG {model_name}: {scg.n_situations} situations, failures "
        f"{', '.join(scg.failures)}; checked with the {result.engine} engine",
        "url": evidence,
    }
    elements["C_estimator"] = {
        "text": (
            f"Estimator {estimator.name} (alpha {estimator.alpha:g}, unseen rows: "
            f"{estimator.unseen})"
            if estimator is not None
            else "Probabilities given, not estimated from data"
        )
    }
    if robust is not None:
        conf = "explicit bounds" if robust.confidence is None else f"{robust.confidence:g}"
        elements["C_confidence"] = {
            "text": f"Transition intervals at confidence {conf} (simultaneous: "
            f"{robust.simultaneous}); a situation is argued on the worst case over them"
        }
        context.append("C_confidence")
    return elements


def _synthesis(synthesis: SynthesisResult, evidence: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The synthesis strategy and its context (the strategy's goals: :func:`_blocked_goals`)."""
    blocked = tuple(synthesis.sinks)
    strategy: dict[str, Any] = {
        "text": f"Argument by blocking the {len(blocked)} situations synthesis made sinks "
        f"({', '.join(blocked) or 'none'}), then over every requirement on the model with "
        f"them blocked (synthesis {'succeeded' if synthesis.success else 'did not succeed'})",
        "supportedBy": [],
        "inContextOf": ["C_synthesis"],
    }
    context = {
        "text": f"Synthesis sank {', '.join(blocked) or 'nothing'} in "
        f"{len(synthesis.iterations)} iterations",
        "url": f"{evidence}#/synthesis",
    }
    return strategy, context


def _blocked_goals(
    elements: dict[str, dict[str, Any]], blocked: tuple[str, ...], evidence: str
) -> None:
    """One goal per blocked situation under the synthesis strategy, then the requirements."""
    strategy = elements["S_synthesis"]
    for sid in blocked:
        goal = f"G_blocked_{_ident(sid)}"
        strategy["supportedBy"].append(goal)
        solution = f"Sn_blocked_{_ident(sid)}"
        elements[goal] = {
            "text": f"Situation {sid} is blocked: the controller never operates in it",
            "supportedBy": [solution],
        }
        elements[solution] = {
            "text": f"Synthesis result: {sid} is a sink of the synthesised model",
            "url": f"{evidence}#/synthesis/sinks",
        }
    strategy["supportedBy"].append("S_requirements")


def _facts(
    i: int,
    j: int,
    prop: Any,
    result: CheckResult,
    robust: RobustResult | None,
    needed: DataNeeded | None,
) -> str:
    """What the evidence says of situation ``i`` and requirement ``j``, in words."""
    facts = f"value {_fmt(float(result.values[i, j]))}"
    if prop.bound is not None:
        facts += f", bound {prop.op}{prop.bound:g}"
    if robust is not None:
        facts += (
            f", robust interval [{_fmt(float(robust.lower[i, j]))}, "
            f"{_fmt(float(robust.upper[i, j]))}]"
        )
    if needed is not None and float(needed.additional[i, j]) > 0:
        facts += f", data still needed: {_fmt(float(needed.additional[i, j]))} transitions"
    return facts


def _situation_goal(
    elements: dict[str, dict[str, Any]],
    goal: str,
    req: str,
    i: int,
    sid: str,
    name: str,
    kind: str,
    facts: str,
    evidence: str,
) -> None:
    """The goal "from ``sid``, ``req`` holds": solved by its check result, or undeveloped."""
    where = f"{sid} ({name})" if name else sid
    node: dict[str, Any] = {"text": f"From {where}, {req} holds", "classes": [kind]}
    if kind in ("solved", "blocked"):
        solution = f"Sn_{req}_{_ident(sid)}"
        node["supportedBy"] = [solution]
        elements[solution] = {
            "text": f"Check result for {sid}: {facts}",
            "url": f"{evidence}#/situations/{i}",
        }
    else:
        node["text"] += f" -- NOT SUPPORTED ({kind.replace('_', ' ')}): {facts}"
        node["undeveloped"] = True
    elements[goal] = node


def _status(
    i: int,
    j: int,
    sid: str,
    result: CheckResult,
    robust: RobustResult | None,
    needed: DataNeeded | None,
    prior: set[str],
    unseen: set[str],
    blocked: Sequence[str],
) -> str:
    if sid in blocked:
        return "blocked"
    if bool(result.violated[i, j]):
        return "failed"
    if sid in unseen:
        return "never_visited"
    if sid in prior:
        return "prior_dominated"
    if robust is not None and bool(robust.violated[i, j]):
        return "undecided"
    if needed is not None and float(needed.additional[i, j]) > 0:
        return "undecided"
    return "solved"


def case_problems(elements: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """What is structurally wrong with a GSN case (empty when it is well formed).

    Every goal is supported or marked undeveloped (never both); every reference names an
    element; ``supportedBy`` leads to goals, strategies or solutions and ``inContextOf`` to
    contexts; ids carry gsn2x's prefixes; every element has text.
    """
    problems: list[str] = []

    def kind(key: str) -> str:
        for name, prefix in sorted(_PREFIX.items(), key=lambda kv: -len(kv[1])):
            if key.startswith(prefix):
                return name
        return ""

    for key, node in elements.items():
        if not kind(key):
            problems.append(f"{key}: no gsn2x prefix")
        if not str(node.get("text", "")).strip():
            problems.append(f"{key}: no text")
        support = list(node.get("supportedBy") or [])
        for ref in support:
            if ref not in elements:
                problems.append(f"{key}: supportedBy {ref} is no element")
            elif kind(ref) not in ("Goal", "Strategy", "Solution"):
                problems.append(f"{key}: supportedBy {ref} is a {kind(ref)}")
        for ref in node.get("inContextOf") or []:
            if ref not in elements:
                problems.append(f"{key}: inContextOf {ref} is no element")
            elif kind(ref) != "Context":
                problems.append(f"{key}: inContextOf {ref} is a {kind(ref)}")
        if kind(key) in ("Goal", "Strategy"):
            undeveloped = bool(node.get("undeveloped"))
            if undeveloped == bool(support):
                problems.append(f"{key}: needs supportedBy or undeveloped (exactly one)")
    referenced = {r for n in elements.values() for r in (n.get("supportedBy") or [])}
    referenced |= {r for n in elements.values() for r in (n.get("inContextOf") or [])}
    roots = [k for k in elements if k not in referenced]
    if len(roots) != 1:
        problems.append(f"expected one top goal, found {roots[:5]}")
    return problems
