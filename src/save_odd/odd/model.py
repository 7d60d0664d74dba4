"""The ODD: its attributes, the Situation Coverage Grid, and classification of observations."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import OddSpecError, UnknownStateError
from save_odd.odd.grid import SituationGrid
from save_odd.odd.situation import OutOfOdd, Situation

if TYPE_CHECKING:  # the pydantic spec loads when an ODD is read, not with every model
    import scipy.sparse as sp

    from save_odd.odd.spec import AttributeSpec, OddSpec

__all__ = ["ODD", "ClassifiedColumns"]

Observation = Mapping[str, object]


@dataclass(frozen=True)
class ClassifiedColumns:
    """Vectorised classification: a situation index per row, -1 where out of the ODD.

    ``reason_code[i]`` indexes ``reasons`` (-1 for rows inside the ODD), so that millions of
    rows need no Python string each.
    """

    index: npt.NDArray[np.int64]
    reason_code: npt.NDArray[np.int16] = field(repr=False)
    reasons: tuple[str, ...] = ()

    def reason(self, row: int) -> str | None:
        """Why row ``row`` is outside the ODD (None when it is a situation)."""
        code = int(self.reason_code[row])
        return None if code < 0 else self.reasons[code]

    @property
    def in_odd(self) -> npt.NDArray[np.bool_]:
        """Rows that are a situation of the grid."""
        return self.index >= 0


@dataclass(frozen=True, eq=False)
class ODD:
    """An Operational Design Domain and its Situation Coverage Grid.

    >>> odd = ODD.from_dict({"name": "t", "attributes": [
    ...     {"name": "d", "values": ["none", "low"]}, {"name": "ttc", "values": ["short", "long"]}],
    ...     "exclude": [{"d": "none", "ttc": "short"}], "failures": {"f1": "crash"}})
    >>> [s.id + ":" + s.name for s in odd.situations]
    ['s1:d=none,ttc=long', 's2:d=low,ttc=short', 's3:d=low,ttc=long']
    """

    spec: OddSpec

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path) -> ODD:
        """Read an ODD from a YAML file: SAVE's layout or ASAM OpenODD 1.0, told by content.

        Errors name file, line and field (for OpenODD, the construct with no SAVE form).
        """
        from save_odd.io.yaml_lines import read_located_yaml
        from save_odd.odd.openodd import is_openodd, spec_from_openodd
        from save_odd.odd.spec import parse_odd_spec

        located = read_located_yaml(path, what="ODD file", error=OddSpecError)
        if is_openodd(located.data):
            return cls._named(spec_from_openodd(located, Path(path)), located.source)
        return cls._named(parse_odd_spec(located), located.source)

    @classmethod
    def from_yaml_string(cls, text: str, *, source: str = "<string>") -> ODD:
        """Read an ODD from YAML text (SAVE's layout or OpenODD 1.0, told by content)."""
        from save_odd.io.yaml_lines import load_located_yaml
        from save_odd.odd.openodd import is_openodd, spec_from_openodd
        from save_odd.odd.spec import parse_odd_spec

        located = load_located_yaml(text, source=source, error=OddSpecError)
        if is_openodd(located.data):
            return cls._named(spec_from_openodd(located, text), source)
        return cls._named(parse_odd_spec(located), source)

    @classmethod
    def _named(cls, spec: OddSpec, source: str) -> ODD:
        """The ODD of a spec read from ``source``; an ODD with no situation names the file."""
        from save_odd.errors import LimitError

        try:
            return cls(spec)
        except (OddSpecError, LimitError) as exc:
            raise type(exc)(f"{source}: {exc}") from None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ODD:
        """Build an ODD from a plain mapping in the YAML layout."""
        from save_odd.io.yaml_lines import LocatedYaml
        from save_odd.odd.spec import parse_odd_spec

        return cls(parse_odd_spec(LocatedYaml(data=dict(data), source="<dict>")))

    def __post_init__(self) -> None:
        if not self.situations:
            raise OddSpecError(f"ODD {self.spec.name!r}: every combination is excluded")

    # -- the grid --------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The ODD's name."""
        return self.spec.name

    @property
    def attributes(self) -> tuple[AttributeSpec, ...]:
        """Attributes in declared order."""
        return self.spec.attributes

    @property
    def attribute_names(self) -> tuple[str, ...]:
        """Attribute names in declared order."""
        return tuple(a.name for a in self.spec.attributes)

    @property
    def failures(self) -> tuple[str, ...]:
        """Failure names in declared order."""
        return tuple(self.spec.failures)

    @cached_property
    def grid(self) -> SituationGrid:
        """The Situation Coverage Grid: situations built on demand, lookups by arithmetic."""
        return SituationGrid(
            self.attribute_names,
            tuple(a.values for a in self.attributes),
            self.spec.exclude,
        )

    @property
    def situations(self) -> SituationGrid:
        """Every valid combination of values, ids ``s1..sN`` in row-major grid order.

        A sequence of :class:`Situation` built when indexed or iterated (a million situations
        hold no million objects); :meth:`situation_ids` and :meth:`situation_names` give every
        id or name at once.
        """
        return self.grid

    @property
    def n_situations(self) -> int:
        """Number of situations."""
        return len(self.grid)

    def situation_ids(self) -> list[str]:
        """Every situation id ``s1..sN``, in grid order."""
        return self.grid.ids()

    def situation_names(self) -> list[str]:
        """Every situation name ``attr=value,...``, in grid order."""
        return self.grid.names()

    def situation_index(self, key: str) -> int:
        """The 0-based index of a situation by id or name, -1 when it is none."""
        return self.grid.index_of(key)

    def situation(self, key: str) -> Situation:
        """A situation by id (``s3``) or name (``density_a=low,...``)."""
        i = self.grid.index_of(key)
        if i < 0:
            raise UnknownStateError(
                f"{key!r} is not a situation of ODD {self.name!r} "
                f"(ids s1..s{len(self.situations)}, or names like {self.situations[0].name!r})"
            )
        return self.grid[i]

    def labels(self) -> dict[str, npt.NDArray[np.bool_]]:
        """Attribute predicates ``"attr=value"`` as masks over the situations."""
        out: dict[str, npt.NDArray[np.bool_]] = {}
        codes = self.grid.codes
        for j, a in enumerate(self.attributes):
            for k, v in enumerate(a.values):
                out[f"{a.name}={v}"] = codes[:, j] == k
        return out

    def possible_transitions(self) -> sp.csr_array:
        """Which situation can follow which in one step: a (situations x situations) bool CSR.

        As the spec's ``ordered``, ``transitions`` and ``max_changes`` say, built without
        situations-squared work (:func:`save_odd.odd.support.possible_transitions`).
        """
        from save_odd.odd.support import possible_transitions

        return possible_transitions(self.spec)

    # -- classification -------------------------------------------------------------------------
    def classify(self, observation: Observation) -> Situation | OutOfOdd:
        """Map one observation to its situation, or say which attribute fell outside the ODD.

        An attribute is read from its own name (a value) or, if it has ``bins``, from the
        observed quantity they name. ``out_of_odd`` ranges are checked for every quantity given.
        """
        for key, (lo, hi) in self.spec.out_of_odd.items():
            if key in observation:
                x = _as_float(observation[key])
                if x is None or not lo <= x <= hi:
                    return OutOfOdd(
                        key,
                        observation[key],
                        f"{key} = {observation[key]!r} is outside the ODD range [{lo:g}, {hi:g}]",
                    )
        values: list[str] = []
        for a in self.attributes:
            if a.name in observation:
                v = str(observation[a.name])
                if v not in a.values:
                    return OutOfOdd(
                        a.name,
                        observation[a.name],
                        f"{a.name} = {v!r} is not one of {list(a.values)}",
                    )
                values.append(v)
            elif a.bins is not None and a.bins.observe in observation:
                raw = observation[a.bins.observe]
                x = _as_float(raw)
                if x is None or math.isnan(x):
                    return OutOfOdd(
                        a.bins.observe, raw, f"{a.bins.observe} = {raw!r} is not a number"
                    )
                values.append(a.values[int(np.searchsorted(a.bins.edges, x, side="right"))])
            else:
                source = f" or {a.bins.observe!r}" if a.bins else ""
                raise OddSpecError(
                    f"observation has no {a.name!r}{source}: got {sorted(observation)}"
                )
        flat = int(
            np.ravel_multi_index(
                [a.values.index(v) for a, v in zip(self.attributes, values, strict=True)],
                [len(a.values) for a in self.attributes],
            )
        )
        idx = int(self.grid.lookup[flat])
        if idx < 0:
            name = ",".join(f"{a.name}={v}" for a, v in zip(self.attributes, values, strict=True))
            return OutOfOdd("*", name, f"combination {name} is excluded from the ODD")
        return self.grid[idx]

    def classify_columns(
        self, columns: Mapping[str, Sequence[Any] | npt.NDArray[Any]]
    ) -> ClassifiedColumns:
        """Vectorised :meth:`classify` over equal-length columns (no Python loop per row)."""
        n = len(next(iter(columns.values()))) if columns else 0
        bad = np.zeros(n, dtype=bool)
        code = np.full(n, -1, dtype=np.int16)
        reasons: list[str] = []

        def mark(mask: npt.NDArray[np.bool_], text: str) -> None:
            if not mask.any():
                return
            new = mask & ~bad
            code[new] = len(reasons)
            reasons.append(text)
            bad[new] = True

        for key, (lo, hi) in self.spec.out_of_odd.items():
            if key in columns:
                x = np.asarray(columns[key], dtype=float)
                mark(~((x >= lo) & (x <= hi)), f"{key} outside [{lo:g}, {hi:g}]")
        codes = []
        for a in self.attributes:
            if a.name in columns:
                table = {v: i for i, v in enumerate(a.values)}
                uniq, inv = _factorize(columns[a.name])
                mapped = np.array([table.get(u, -1) for u in uniq], dtype=np.int64)[inv]
                mark(mapped < 0, f"{a.name} not one of {list(a.values)}")
                codes.append(np.maximum(mapped, 0))
            elif a.bins is not None and a.bins.observe in columns:
                x = np.asarray(columns[a.bins.observe], dtype=float)
                mark(np.isnan(x), f"{a.bins.observe} is not a number")
                codes.append(np.searchsorted(np.asarray(a.bins.edges), x, side="right"))
            else:
                source = f" or {a.bins.observe!r}" if a.bins else ""
                raise OddSpecError(f"no column {a.name!r}{source}: got {sorted(columns)}")
        flat = np.ravel_multi_index(codes, [len(a.values) for a in self.attributes])
        index = self.grid.lookup[flat]
        mark(index < 0, "combination excluded from the ODD")
        index = np.where(bad, -1, index).astype(np.int64)
        return ClassifiedColumns(index=index, reason_code=code, reasons=tuple(reasons))

    def to_dict(self) -> dict[str, Any]:
        """The specification as plain data (round-trips through :meth:`from_dict`)."""
        return self.spec.model_dump(mode="json", exclude_none=True)


def _factorize(column: Any) -> tuple[npt.NDArray[np.str_], npt.NDArray[np.intp]]:
    """Distinct values of a column as text, and each row's position among them.

    A pandas categorical (what dictionary-encoded Parquet columns become) is read from its
    codes without looking at a string per row; anything else is compared as text.
    """
    categorical = getattr(column, "cat", column)  # a Series of dtype category: its accessor
    codes = getattr(categorical, "codes", None)
    categories = getattr(categorical, "categories", None)
    if codes is not None and categories is not None:
        inv = np.asarray(codes, dtype=np.intp)
        uniq = np.asarray(categories).astype(str)
        if (inv < 0).any():  # missing values read as the text "nan", as below
            inv = np.where(inv < 0, uniq.size, inv)
            uniq = np.append(uniq, "nan")
        return uniq, inv
    uniq, inv = np.unique(np.asarray(column).astype(str), return_inverse=True)
    return uniq, inv.reshape(-1)


def _as_float(value: object) -> float | None:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
