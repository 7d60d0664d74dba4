"""The fields of an SCG file besides its matrices, shared by the JSON and the NPZ formats."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from save_odd.errors import NotStochasticError, OddSpecError, SaveOddError, ScgFormatError
from save_odd.io.fields import check_keys, int_value, name_list
from save_odd.odd import ODD
from save_odd.scg.estimators import EstimatorConfig, Matrix, validate_stochastic
from save_odd.scg.model import AugmentedSCG
from save_odd.scg.states import chained

__all__ = [
    "FORMAT_FIELDS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "HEADER_FIELDS",
    "assemble",
    "check_count_sums",
    "check_format",
    "header_fields",
    "parse_odd",
]

FORMAT_NAME = "save-odd/augmented-scg"
FORMAT_VERSION = 1
FORMAT_FIELDS: Mapping[str, Any] = MappingProxyType(
    {"format": FORMAT_NAME, "version": FORMAT_VERSION}
)
"""The first two fields of every file this version writes (JSON and ``.npz`` header alike)."""

HEADER_FIELDS = (
    "names",
    "labels",
    "sinks",
    "estimator",
    "unseen",
    "prior_dominated",
    "out_of_odd_rows",
    "odd",
)
"""Optional fields besides the states and the matrices."""


def _model_has(name: str) -> bool:
    """Whether this version's AugmentedSCG has the field ``name`` (a newer file may carry it)."""
    return name in {f.name for f in dataclasses.fields(AugmentedSCG)}


def header_fields(scg: AugmentedSCG) -> dict[str, Any]:
    """The plain-data fields of ``scg`` other than its states and matrices.

    ``names`` is the model's sequence as it is (perhaps the lazy grid form): a writer lists it.
    """
    est = scg.estimator
    estimator: dict[str, Any] | None = None
    if est is not None:
        estimator = {
            "name": est.name,
            "alpha": est.alpha,
            "prior_weight": est.prior_weight,
            "unseen": est.unseen,
        }
        support = getattr(est, "support", "all")
        if support != "all":
            estimator["support"] = support
    out: dict[str, Any] = {
        "names": scg.names,  # each writer lists them (or not: the ODD's grid in .npz)
        "labels": {k: sorted(v, key=scg.index) for k, v in scg.extra_labels.items()},
        "sinks": list(scg.sinks),
        "estimator": estimator,
        "unseen": list(scg.unseen),
        "out_of_odd_rows": scg.out_of_odd_rows,
        "odd": None if scg.odd is None else scg.odd.to_dict(),
    }
    dominated = getattr(scg, "prior_dominated", ())
    if dominated:
        out["prior_dominated"] = list(dominated)
    return out


def check_format(data: Any, source: str) -> None:
    """The header of a model file: this format and version, the required keys, no other.

    Raises:
        ScgFormatError: One line naming ``source`` and the field.
    """
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise ScgFormatError(f"{source}: not a {FORMAT_NAME} file (missing 'format' field)")
    if data.get("version") != FORMAT_VERSION:
        raise ScgFormatError(
            f"{source}: version {data.get('version')!r} is not supported "
            f"(this is version {FORMAT_VERSION})"
        )
    check_keys(
        data,
        source,
        ScgFormatError,
        required=("format", "version", "situations", "failures", "matrix"),
        optional=(*HEADER_FIELDS, "counts", "prior"),
    )


def check_count_sums(counts: Any, states: Sequence[str], source: str) -> None:
    """Refuse counts whose row sums overflow (the estimator divides by them)."""
    with np.errstate(over="ignore"):
        sums = np.asarray(counts.sum(axis=1)).ravel()
    bad = np.flatnonzero(~np.isfinite(sums))
    if bad.size:
        raise ScgFormatError(
            f"{source}, counts: the counts out of {states[int(bad[0])]!r} overflow when summed"
        )


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScgFormatError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _estimator(value: Any, source: str) -> EstimatorConfig | None:
    if value is None:
        return None
    where = f"{source}, estimator"
    est = check_keys(
        value,
        where,
        ScgFormatError,
        required=("name", "alpha", "unseen"),
        optional=("prior_weight", "support"),
    )
    weight = est.get("prior_weight")
    for key in ("name", "unseen", "support"):
        if key in est and not isinstance(est[key], str):
            raise ScgFormatError(f"{where}.{key}: expected a string, got {est[key]!r}")
    extra: dict[str, Any] = {}
    support = est.get("support", "all")
    if "support" in {f.name for f in dataclasses.fields(EstimatorConfig)}:
        extra["support"] = support
    elif support != "all":
        raise ScgFormatError(f"{where}.support: {support!r} is not supported (only 'all')")
    try:
        return EstimatorConfig(
            est["name"],
            _number(est["alpha"], f"{where}.alpha"),
            None if weight is None else _number(weight, f"{where}.prior_weight"),
            est["unseen"],
            **extra,
        )
    except ScgFormatError:
        raise
    except SaveOddError as exc:
        raise ScgFormatError(f"{where}: {exc}") from None


def _labels(value: Any, source: str) -> dict[str, frozenset[str]]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ScgFormatError(f"{source}, labels: expected an object of name lists")
    return {
        str(k): frozenset(name_list(v, f"{source}, labels.{k}", ScgFormatError))
        for k, v in value.items()
    }


def parse_odd(value: Any, source: str) -> ODD | None:
    """The embedded ODD (None when absent), its errors naming the file and ``odd``."""
    if not value:
        return None
    try:
        from save_odd.io.yaml_lines import LocatedYaml
        from save_odd.odd.spec import parse_odd_spec

        return ODD(parse_odd_spec(LocatedYaml(data=value, source=f"{source}, odd")))
    except OddSpecError as exc:
        message = str(exc)
        raise OddSpecError(
            message if message.startswith(source) else f"{source}, odd: {message}"
        ) from None


def assemble(
    data: Mapping[str, Any],
    *,
    situations: Sequence[str],
    failures: tuple[str, ...],
    matrix: Matrix,
    counts: Any,
    prior: Any,
    odd: ODD | None,
    source: str,
    names: Sequence[str] | None = None,
) -> AugmentedSCG:
    """The model from its decoded states and matrices plus the header fields in ``data``.

    Every field is checked before use and named on error; the rows must be stochastic and
    the counts' row sums finite (:func:`check_count_sums`). The model stores the counts as
    its rule says, whatever storage the file used. ``names``, when given, replaces
    ``data["names"]`` (already known to be valid).
    """
    if counts is not None:
        check_count_sums(counts, chained(situations, failures), source)
    extra: dict[str, Any] = {}
    dominated = name_list(
        data.get("prior_dominated") or [], f"{source}, prior_dominated", ScgFormatError
    )
    if _model_has("prior_dominated"):
        extra["prior_dominated"] = dominated
    try:
        scg = AugmentedSCG(
            situations=situations,
            failures=failures,
            matrix=matrix,
            counts=counts,
            names=names
            if names is not None
            else name_list(data.get("names") or [], f"{source}, names", ScgFormatError),
            extra_labels=_labels(data.get("labels"), source),
            sinks=name_list(data.get("sinks") or [], f"{source}, sinks", ScgFormatError),
            estimator=_estimator(data.get("estimator"), source),
            unseen=name_list(data.get("unseen") or [], f"{source}, unseen", ScgFormatError),
            odd=odd,
            prior=prior,
            out_of_odd_rows=int_value(
                data.get("out_of_odd_rows", 0), f"{source}, out_of_odd_rows", ScgFormatError
            ),
            **extra,
        )
    except (ScgFormatError, OddSpecError):
        raise
    except SaveOddError as exc:
        raise type(exc)(f"{source}: {exc}") from None
    try:
        validate_stochastic(scg.matrix, scg.states)
    except NotStochasticError as exc:
        raise NotStochasticError(f"{source}: {exc}") from None
    return scg
