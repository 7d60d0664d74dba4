"""ASAM OpenODD 1.0 in and out: an ODD specification as an OpenODD YAML document and back.

The mapping, both ways:

- each attribute is a categorical concept of the ``TAXONOMY`` (its values, in order); each
  observed quantity (a ``bins.observe`` or an ``out_of_odd`` key) a numeric one (``float``);
- the ODD is one root module of ``MODULES``: its ``INCLUDE_AND`` lists every attribute with
  all its values and every ``out_of_odd`` range (``"[low .. high]"``); its ``EXCLUDE_OR``
  refers to one module per exclusion, whose ``INCLUDE_AND`` is that partial assignment;
- what OpenODD has no construct for (the bins that turn a quantity into values, the failures,
  the possible transitions) travels in the root module's ``METADATA`` under ``save_odd``.

On import a foreign document is read by the same rules, a little wider: a categorical
restriction in ``INCLUDE_AND`` excludes the values it leaves out, ``EXCLUDE_AND`` and
``EXCLUDE_OR`` of categorical conditions become exclusions, module references are followed,
numeric ranges become ``out_of_odd``. A construct outside them is one line naming the file and
the construct. Every document is first read by ``openodd-py`` (OpenODD's own reader), so what
OpenODD itself rejects is rejected with its message.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from save_odd.errors import DependencyNotInstalled, OddSpecError
from save_odd.io.yaml_lines import LocatedYaml, format_loc
from save_odd.odd.spec import OddSpec

__all__ = [
    "MAX_OPENODD_EXCLUSIONS",
    "is_openodd",
    "openodd_document",
    "openodd_text",
    "spec_from_openodd",
]

MAX_OPENODD_EXCLUSIONS = 100_000
"""The most exclusions an imported OpenODD document may expand to (lists multiply)."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_SAVE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_RANGE = re.compile(rf"^\[\s*({_NUMBER})\s*(?:\.\.|,)\s*({_NUMBER})\s*\]$")
_COMPARE = re.compile(rf"^(<=|>=|<|>)\s*({_NUMBER})$")
_TOP_KEYS = ("TAXONOMY", "MODULES")
_MODULE_KEYS = frozenset(
    {"METADATA", "TITLE", "DESCRIPTION", "INCLUDE_AND", "INCLUDE_OR", "EXCLUDE_AND", "EXCLUDE_OR"}
)
_INSTALL = "OpenODD files need openodd-py: pip install 'save-odd[formats]'"


def is_openodd(data: object) -> bool:
    """Whether a parsed YAML document is OpenODD (it has a top-level ``TAXONOMY``)."""
    return isinstance(data, dict) and "TAXONOMY" in data


# -- out -----------------------------------------------------------------------------------------
def _number(x: float) -> str:
    return repr(float(x))


def _range_text(key: str, lo: float, hi: float) -> str:
    if math.isfinite(lo) and math.isfinite(hi):
        return f"[{_number(lo)} .. {_number(hi)}]"
    if math.isfinite(lo):
        return f">= {_number(lo)}"
    if math.isfinite(hi):
        return f"<= {_number(hi)}"
    raise OddSpecError(f"out_of_odd.{key}: the range [-inf, inf] has no OpenODD form")


def _module_name(name: str) -> str:
    text = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
    return text if _NAME.match(text) else f"odd_{text}"


def openodd_document(spec: OddSpec) -> dict[str, Any]:
    """The ODD as an OpenODD 1.0 document (plain data, keys in the order written).

    Raises:
        OddSpecError: A quantity's name is no OpenODD name, or a range has no OpenODD form.
    """
    quantities: list[str] = []
    for a in spec.attributes:
        if a.bins is not None and a.bins.observe not in quantities:
            quantities.append(a.bins.observe)
    quantities += [q for q in spec.out_of_odd if q not in quantities]
    for q in quantities:
        if not _NAME.match(q):
            raise OddSpecError(
                f"observed quantity {q!r}: not a name OpenODD accepts ({_NAME.pattern})"
            )
    taxonomy: dict[str, Any] = {a.name: list(a.values) for a in spec.attributes}
    taxonomy.update({q: "float" for q in quantities})
    root = _module_name(spec.name)
    include: dict[str, Any] = {a.name: list(a.values) for a in spec.attributes}
    include.update({q: _range_text(q, lo, hi) for q, (lo, hi) in spec.out_of_odd.items()})
    extra: dict[str, Any] = {}
    bins = {
        a.name: {"observe": a.bins.observe, "edges": list(a.bins.edges)}
        for a in spec.attributes
        if a.bins
    }
    if bins:
        extra["bins"] = bins
    if spec.failures:
        extra["failures"] = dict(spec.failures)
    ordered = [a.name for a in spec.attributes if a.ordered]
    if ordered:
        extra["ordered"] = ordered
    transitions = {
        a.name: [list(pair) for pair in a.transitions]
        for a in spec.attributes
        if a.transitions is not None
    }
    if transitions:
        extra["transitions"] = transitions
    if spec.max_changes is not None:
        extra["max_changes"] = spec.max_changes
    module: dict[str, Any] = {
        "METADATA": {"name": spec.name, "save_odd": extra} if extra else {"name": spec.name},
        "DESCRIPTION": f"The ODD {spec.name!r}, written by SAVE-ODD",
        "INCLUDE_AND": include,
    }
    modules: dict[str, Any] = {root: module}
    if spec.exclude:
        refs: dict[str, bool] = {}
        for k, entry in enumerate(spec.exclude, start=1):
            name = f"{root}.exclude_{k}"
            refs[name] = True
            modules[name] = {"INCLUDE_AND": dict(entry)}
        module["EXCLUDE_OR"] = refs
    return {"TAXONOMY": taxonomy, "MODULES": modules}


def openodd_text(spec: OddSpec) -> str:
    """The ODD as OpenODD 1.0 YAML text (every literal quoted, so no value reads as a number)."""
    import yaml

    head = (
        f"# ASAM OpenODD 1.0: the ODD {spec.name!r}, written by SAVE-ODD.\n"
        "# METADATA.save_odd holds what OpenODD has no construct for (bins, failures).\n"
    )
    body = yaml.safe_dump(
        openodd_document(spec),
        sort_keys=False,
        default_flow_style=None,
        allow_unicode=True,
        width=100,
    )
    return head + body


# -- in ------------------------------------------------------------------------------------------
def _validate(source: str, text_or_path: str | Path) -> None:
    """Have OpenODD's own reader check the document (its message, one line)."""
    try:
        import openodd
    except ImportError:
        raise DependencyNotInstalled(f"{source}: {_INSTALL}") from None
    try:
        openodd.load_openodd(text_or_path)
    except (openodd.OpenOddError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise OddSpecError(f"{source}: not OpenODD 1.0 that openodd-py reads: {first}") from None


class _Reader:
    """One OpenODD document's restrictions collected as SAVE's exclusions and ranges."""

    def __init__(self, located: LocatedYaml) -> None:
        self.located = located
        self.source = located.source
        self.values: dict[str, tuple[str, ...]] = {}
        self.save_name: dict[str, str] = {}
        self.quantities: set[str] = set()
        self.exclude: list[dict[str, str]] = []
        self.ranges: dict[str, tuple[float, float]] = {}
        self.modules: dict[str, Any] = {}
        self.seen: set[str] = set()

    def fail(self, path: Sequence[str | int], what: str) -> OddSpecError:
        line = self.located.line_of(path)
        where = f", line {line}" if line is not None else ""
        return OddSpecError(f"{self.source}{where}, {format_loc(path)}: {what}")

    # taxonomy -----------------------------------------------------------------------------
    def taxonomy(self, node: Any, path: tuple[str, ...]) -> None:
        if not isinstance(node, dict):
            raise self.fail(path, "expected a mapping of concepts")
        for key, value in node.items():
            here = (*path, str(key))
            concept = ".".join(here[1:])
            if isinstance(value, dict):
                self.taxonomy(value, here)
            elif isinstance(value, list):
                self.categorical(concept, [_literal(v) for v in value], here)
            elif isinstance(value, str) and value.split()[:1] == ["boolean"]:
                self.categorical(concept, ["false", "true"], here)
            elif isinstance(value, str) and value.split()[:1] in (["float"], ["integer"]):
                self.quantities.add(concept)
            else:
                raise self.fail(
                    here, f"concept type {value!r} has no SAVE form (list, float, integer, boolean)"
                )

    def categorical(self, concept: str, values: list[str], path: tuple[str, ...]) -> None:
        name = concept.replace(".", "_")
        if not _SAVE_NAME.match(name):
            raise self.fail(path, f"concept {concept!r} is no SAVE attribute name")
        if name in self.save_name.values():
            raise self.fail(path, f"concept {concept!r} and another both map to attribute {name!r}")
        self.values[concept] = tuple(values)
        self.save_name[concept] = name

    # modules ------------------------------------------------------------------------------
    def module(self, name: str, path: tuple[str | int, ...]) -> dict[str, Any]:
        body = self.modules.get(name)
        if not isinstance(body, dict):
            raise self.fail(path, f"module {name!r} is not a module of the document")
        for key in body:
            if key not in _MODULE_KEYS:
                raise self.fail(("MODULES", name, str(key)), f"{key} has no SAVE form")
        return body

    def bound(self, name: str) -> None:
        """Apply a module that must hold (a root, or one a root requires)."""
        if name in self.seen:
            return
        self.seen.add(name)
        body = self.module(name, ("MODULES", name))
        include = body.get("INCLUDE_AND")
        if "INCLUDE_OR" in body:
            section = body["INCLUDE_OR"]
            if not isinstance(section, dict) or len(section) != 1:
                raise self.fail(
                    ("MODULES", name, "INCLUDE_OR"),
                    "INCLUDE_OR of several conditions (a union) has no SAVE form",
                )
            include = section
        for concept, expr in _section(self, include, ("MODULES", name, "INCLUDE_AND")):
            at: tuple[str | int, ...] = ("MODULES", name, "INCLUDE_AND", concept)
            if concept in self.values:
                allowed = self.literals(concept, expr, at)
                for v in self.values[concept]:
                    if v not in allowed:
                        self.add_exclusions([(concept, (v,))], at)
            elif concept in self.quantities:
                self.narrow(concept, expr, at)
            elif concept in self.modules:
                if expr is True:
                    self.bound(concept)
                elif expr is False:
                    self.add_exclusions(self.conjunction(concept, at), at)
                else:
                    raise self.fail(at, "a module reference must be true or false")
            else:
                raise self.fail(at, f"{concept!r} is no concept or module of the document")
        if "EXCLUDE_AND" in body:
            where: tuple[str | int, ...] = ("MODULES", name, "EXCLUDE_AND")
            terms = []
            for concept, expr in _section(self, body["EXCLUDE_AND"], where):
                terms.append((concept, self.categorical_term(concept, expr, (*where, concept))))
            self.add_exclusions(terms, where)
        if "EXCLUDE_OR" in body:
            where = ("MODULES", name, "EXCLUDE_OR")
            for concept, expr in _section(self, body["EXCLUDE_OR"], where):
                here = (*where, concept)
                if concept in self.modules:
                    if expr is not True:
                        raise self.fail(here, "an excluded module reference must be true")
                    self.add_exclusions(self.conjunction(concept, here), here)
                else:
                    self.add_exclusions(
                        [(concept, self.categorical_term(concept, expr, here))], here
                    )

    def conjunction(
        self, name: str, path: tuple[str | int, ...]
    ) -> list[tuple[str, tuple[str, ...]]]:
        """The categorical conjunction a referenced module stands for (to exclude it)."""
        body = self.module(name, path)
        sections = [k for k in body if k not in ("METADATA", "TITLE", "DESCRIPTION")]
        section = body.get("INCLUDE_AND", body.get("INCLUDE_OR"))
        if sections not in (["INCLUDE_AND"], ["INCLUDE_OR"]) or (
            "INCLUDE_OR" in body and isinstance(section, dict) and len(section) != 1
        ):
            raise self.fail(
                ("MODULES", name),
                "an excluded module must be one INCLUDE_AND of categorical conditions",
            )
        where = ("MODULES", name, sections[0])
        return [
            (c, self.categorical_term(c, e, (*where, c))) for c, e in _section(self, section, where)
        ]

    def categorical_term(
        self, concept: str, expr: Any, path: tuple[str | int, ...]
    ) -> tuple[str, ...]:
        if concept not in self.values:
            kind = "numeric" if concept in self.quantities else "unknown"
            raise self.fail(path, f"excluding by a {kind} concept has no SAVE form")
        return self.literals(concept, expr, path)

    def literals(self, concept: str, expr: Any, path: tuple[str | int, ...]) -> tuple[str, ...]:
        items = expr if isinstance(expr, list) else [expr]
        out = tuple(_literal(v) for v in items)
        for v in out:
            if v not in self.values[concept]:
                raise self.fail(path, f"{v!r} is not one of {list(self.values[concept])}")
        return out

    def narrow(self, concept: str, expr: Any, path: tuple[str | int, ...]) -> None:
        text = str(expr).strip() if isinstance(expr, str | int | float) else ""
        lo, hi = -math.inf, math.inf
        m, c = _RANGE.match(text), _COMPARE.match(text)
        if m:
            lo, hi = float(m.group(1)), float(m.group(2))
        elif c and c.group(1) in (">=", ">"):
            lo = float(c.group(2))
        elif c:
            hi = float(c.group(2))
        else:
            raise self.fail(path, f"{expr!r} is no numeric range SAVE maps ([low .. high], >=, <=)")
        old_lo, old_hi = self.ranges.get(concept, (-math.inf, math.inf))
        self.ranges[concept] = (max(lo, old_lo), min(hi, old_hi))

    def add_exclusions(
        self, terms: Sequence[tuple[str, tuple[str, ...]]], path: tuple[str | int, ...]
    ) -> None:
        if not terms:
            raise self.fail(path, "an empty exclusion would exclude every situation")
        count = math.prod(len(vs) for _, vs in terms)
        if len(self.exclude) + count > MAX_OPENODD_EXCLUSIONS:
            raise self.fail(path, f"expands to more than {MAX_OPENODD_EXCLUSIONS} exclusions")
        names = [self.save_name[c] for c, _ in terms]
        for combo in itertools.product(*(vs for _, vs in terms)):
            self.exclude.append(dict(zip(names, combo, strict=True)))


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _section(reader: _Reader, section: Any, path: tuple[str | int, ...]) -> list[tuple[str, Any]]:
    if section is None:
        return []
    if not isinstance(section, dict):
        raise reader.fail(path, "a section maps concepts to expressions")
    return [(str(k), v) for k, v in section.items()]


def _references(body: Any) -> set[str]:
    out: set[str] = set()
    if isinstance(body, dict):
        for key in ("INCLUDE_AND", "INCLUDE_OR", "EXCLUDE_AND", "EXCLUDE_OR"):
            section = body.get(key)
            if isinstance(section, dict):
                out.update(str(k) for k in section)
    return out


def spec_from_openodd(located: LocatedYaml, text_or_path: str | Path | None = None) -> OddSpec:
    """Read an OpenODD 1.0 document as an ODD specification.

    Args:
        located: The parsed document with its lines.
        text_or_path: The same document as text or a path, for OpenODD's own reader to check
            first (None: skip that check).

    Raises:
        OddSpecError: One line naming the file and the construct that has no SAVE form.
        DependencyNotInstalled: openodd-py is missing.
    """
    source = located.source
    data = located.data
    if not is_openodd(data):
        raise OddSpecError(f"{source}: not an OpenODD document (no TAXONOMY)")
    if text_or_path is not None:
        _validate(source, text_or_path)
    reader = _Reader(located)
    for key in data:
        if key not in _TOP_KEYS:
            raise reader.fail((str(key),), f"{key} has no SAVE form (only TAXONOMY and MODULES)")
    reader.taxonomy(data["TAXONOMY"], ("TAXONOMY",))
    if not reader.values:
        raise reader.fail(("TAXONOMY",), "no categorical concept: the ODD would have no attribute")
    modules = data.get("MODULES") or {}
    if not isinstance(modules, dict):
        raise reader.fail(("MODULES",), "expected a mapping of modules")
    reader.modules = {str(k): v for k, v in modules.items()}
    referenced: set[str] = set()
    for body in reader.modules.values():
        referenced |= _references(body)
    roots = [m for m in reader.modules if m not in referenced]
    for root in roots:
        reader.bound(root)
    meta: Mapping[str, Any] = {}
    name = Path(source).name.split(".")[0] or "openodd"
    if roots:
        raw = reader.modules[roots[0]]
        meta_raw = raw.get("METADATA") if isinstance(raw, dict) else None
        meta = meta_raw if isinstance(meta_raw, dict) else {}
        name = str(meta.get("name", roots[0]))
    extra = meta.get("save_odd") or {}
    if not isinstance(extra, dict):
        raise reader.fail(("MODULES", roots[0], "METADATA", "save_odd"), "expected a mapping")
    return _build(reader, name, extra, roots)


def _build(reader: _Reader, name: str, extra: Mapping[str, Any], roots: list[str]) -> OddSpec:
    where = ("MODULES", roots[0], "METADATA", "save_odd") if roots else ("TAXONOMY",)
    bins = extra.get("bins") or {}
    ordered = extra.get("ordered") or []
    transitions = extra.get("transitions") or {}
    if (
        not isinstance(bins, dict)
        or not isinstance(transitions, dict)
        or not isinstance(ordered, list)
    ):
        raise reader.fail(where, "bins and transitions must be mappings, ordered a list")
    by_save = {reader.save_name[c]: c for c in reader.values}
    for key in (*bins, *transitions, *ordered):
        if str(key) not in by_save:
            raise reader.fail(where, f"{key!r} is not an attribute of the TAXONOMY")
    attributes = []
    for concept, values in reader.values.items():
        attr = reader.save_name[concept]
        entry: dict[str, Any] = {"name": attr, "values": list(values)}
        if attr in bins:
            entry["bins"] = bins[attr]
        if attr in ordered:
            entry["ordered"] = True
        if attr in transitions:
            entry["transitions"] = transitions[attr]
        attributes.append(entry)
    document: dict[str, Any] = {
        "name": name,
        "attributes": attributes,
        "exclude": reader.exclude,
        "out_of_odd": {k.replace(".", "_"): list(v) for k, v in reader.ranges.items()},
    }
    if "failures" in extra:
        document["failures"] = extra["failures"]
    if "max_changes" in extra:
        document["max_changes"] = extra["max_changes"]
    unknown = sorted(set(extra) - {"bins", "ordered", "transitions", "failures", "max_changes"})
    if unknown:
        raise reader.fail(where, f"unknown fields {unknown}")
    try:
        return OddSpec.model_validate(document)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = format_loc([p for p in err["loc"] if isinstance(p, str | int)])
        raise OddSpecError(
            f"{reader.source}: the ODD it describes is not valid: {loc}: {err['msg']}"
        ) from None
