"""Storm's explicit DRN format: an augmented SCG out (every situation initial) and a DTMC in.

A written file is a ``@type: DTMC`` with one ``action 0`` per state, the states in the SCG's
order (situations, then failures), every situation marked ``init`` and labelled by its id (up to
:data:`~save_odd.scg.explicit_files.ID_LABELS` situations; beyond, ``s<k>`` is state ``k-1``), and
each of the model's labels on its states (quoted, so ``"ttc=short"`` stays one label). Storm
builds it with ``stormpy.build_model_from_drn`` and checks every situation in one run.

A read file must be a DTMC without parameters; rewards are skipped. Its labels named as
failures become the SCG's failures (:func:`save_odd.scg.explicit_files.scg_from_explicit`).
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from save_odd.errors import ScgFormatError
from save_odd.io.text import read_text
from save_odd.scg.explicit_files import (
    ID_LABELS,
    MAX_FILE_STATES,
    MAX_FILE_TRANSITIONS,
    explicit_model,
    scg_from_explicit,
)
from save_odd.scg.model import AugmentedSCG

__all__ = ["drn_text", "read_drn", "write_drn"]

_REWARD = re.compile(r"^\[[^\]]*\]\s*")
_ID = re.compile(r"^s[0-9]+$")


def _quoted(name: str) -> str:
    if '"' in name or "\n" in name:
        raise ScgFormatError(f"label {name!r} cannot be written to DRN (it has a quote)")
    return f'"{name}"'


def drn_text(scg: AugmentedSCG) -> str:
    """The SCG as DRN text (see the module docstring).

    Raises:
        LimitError: More transitions than a model file may have.
    """
    model = explicit_model(scg, "DRN export")
    n, k = model.n_states, model.n_situations
    per_state: list[list[str]] = [[] for _ in range(n)]
    for name, states in model.labels.items():
        text = _quoted(name)
        for s in states.tolist():
            per_state[s].append(text)
    ids = model.ids
    own = k if k <= ID_LABELS else 0  # the situations labelled by their id
    lines = [
        "// SAVE-ODD augmented SCG: states are situations (every one initial), then failures",
        "@type: DTMC",
        "@parameters",
        "",
        "@reward_models",
        "",
        "@nr_states",
        str(n),
        "@nr_choices",
        str(n),
        "@model",
    ]
    indptr = model.indptr.tolist()
    # one format call per transition, at C speed; repr keeps every probability exact
    branches = list(map("\t\t{} : {!r}".format, model.indices.tolist(), model.data.tolist()))
    for i in range(n):
        head = f"state {i} init " if i < k else f"state {i} "
        labels = " ".join([_quoted(ids[i]), *per_state[i]] if i < own else per_state[i])
        lines.append(head + labels)
        lines.append("\taction 0")
        lines.extend(branches[indptr[i] : indptr[i + 1]])
    return "\n".join(lines) + "\n"


def write_drn(scg: AugmentedSCG, path: str | Path) -> None:
    """Write the SCG as a DRN file (see :func:`drn_text`)."""
    Path(path).write_text(drn_text(scg), encoding="utf-8")


def _labels(text: str, source: str, line: int) -> list[str]:
    try:
        return shlex.split(text, posix=True)
    except ValueError:
        raise ScgFormatError(f"{source}, line {line}: unbalanced quotes in the labels") from None


_SECTIONS = (
    "@type",
    "@value_type",
    "@parameters",
    "@placeholders",
    "@reward_models",
    "@nr_states",
    "@nr_choices",
    "@model",
)
"""The DRN sections SAVE reads (any other is refused)."""


def read_drn(path: str | Path, failures: Sequence[str] | None = None) -> AugmentedSCG:
    """Read a DRN DTMC as an augmented SCG.

    Args:
        path: The ``.drn`` file.
        failures: The labels that are failures (None: those inside a ``failure`` label, as
            SAVE writes them).

    Raises:
        ScgFormatError: One line naming the file, line and construct.
    """
    source = str(path)
    text = read_text(path, what="DRN file", error=ScgFormatError)
    reader = _DrnReader(source)
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line and not line.startswith("//"):
            reader.read(number, line)
    return reader.scg(failures)


class _DrnReader:
    """The DRN parser's state, one line at a time (:func:`read_drn`)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.section = ""
        self.n_states: int | None = None
        self.state = -1
        self.targets: list[int] = []
        self.probs: list[float] = []
        self.starts: list[int] = []
        self.state_labels: dict[str, list[int]] = {}
        self.ids: list[str | None] = []
        self.actions = 0

    def fail(self, line: int, what: str) -> ScgFormatError:
        return ScgFormatError(f"{self.source}, line {line}: {what}")

    def read(self, number: int, line: str) -> None:
        """Take one line that is neither blank nor a comment."""
        if line.startswith("@"):
            self.header(number, line)
            return
        section = self.section
        if section == "@parameters":
            raise self.fail(number, f"parameters ({line}): a parametric model is no SCG")
        if section in ("@reward_models", "@placeholders", "@type", "@value_type"):
            return
        if section in ("@nr_states", "@nr_choices"):
            self.count(number, line)
            return
        if section != "@model":
            raise self.fail(number, "text before @model")
        if self.n_states is None:
            raise self.fail(number, "@model before @nr_states")
        if line.startswith("state "):
            self.new_state(number, line, self.n_states)
        elif line.startswith("action"):
            if self.state < 0:
                raise self.fail(number, "an action before any state")
            self.actions += 1
            if self.actions > 1:
                raise self.fail(number, f"state {self.state} has a second action: an MDP is no SCG")
        else:
            self.transition(number, line)

    def header(self, number: int, line: str) -> None:
        key, _, value = line.partition(":")
        self.section = key.strip()
        value = value.strip()
        if self.section == "@type" and value != "DTMC":
            raise self.fail(number, f"@type {value or '?'}: only a DTMC is an SCG")
        if self.section == "@value_type" and value != "double":
            raise self.fail(number, f"@value_type {value}: only double probabilities are read")
        if self.section not in _SECTIONS:
            raise self.fail(number, f"{self.section} is no DRN section SAVE reads")

    def count(self, number: int, line: str) -> None:
        if not line.isdigit():
            raise self.fail(number, f"{self.section} must be a whole number, got {line!r}")
        if self.section == "@nr_states":
            self.n_states = int(line)
            if not 1 <= self.n_states <= MAX_FILE_STATES:
                raise self.fail(
                    number, f"@nr_states {self.n_states} is not in 1..{MAX_FILE_STATES:,}"
                )

    def new_state(self, number: int, line: str, n_states: int) -> None:
        parts = line.split(None, 2)
        state = self.state
        if len(parts) < 2 or not parts[1].isdigit() or int(parts[1]) != state + 1:
            raise self.fail(number, f"expected state {state + 1}, got {line[:40]!r}")
        if state + 1 >= n_states:
            raise self.fail(number, f"more states than @nr_states {n_states}")
        if state >= 0 and self.actions != 1:
            raise self.fail(
                number, f"state {state} has {self.actions} actions; a DTMC state has one"
            )
        self.state = state = state + 1
        self.actions = 0
        rest = _REWARD.sub("", parts[2]) if len(parts) > 2 else ""
        own: str | None = None
        for label in _labels(rest, self.source, number):
            if label == "init":
                continue
            self.state_labels.setdefault(label, []).append(state)
            if own is None and _ID.match(label):
                own = label
        self.ids.append(own)
        self.starts.append(len(self.targets))

    def transition(self, number: int, line: str) -> None:
        target, colon, value = line.partition(":")
        try:
            t, p = int(target), float(value)
        except ValueError:
            raise self.fail(number, f"expected 'target : probability', got {line[:40]!r}") from None
        if not colon or self.state < 0 or self.actions != 1:
            raise self.fail(number, f"a transition outside a state's action: {line[:40]!r}")
        self.targets.append(t)
        self.probs.append(p)
        if len(self.targets) > MAX_FILE_TRANSITIONS:
            raise self.fail(number, f"more than {MAX_FILE_TRANSITIONS:,} transitions")

    def scg(self, failures: Sequence[str] | None) -> AugmentedSCG:
        """The SCG of everything read (refused when the model is incomplete)."""
        source, n_states = self.source, self.n_states
        if n_states is None or self.state + 1 != n_states:
            got = self.state + 1
            raise ScgFormatError(
                f"{source}: @nr_states says {n_states}, the model lists {got} states"
            )
        if self.actions != 1:
            raise ScgFormatError(f"{source}: state {self.state} has no action")
        indptr: npt.NDArray[np.int64] = np.array([*self.starts, len(self.targets)], dtype=np.int64)
        labels = {k: np.array(v, dtype=np.int64) for k, v in self.state_labels.items()}
        return scg_from_explicit(
            source,
            indptr,
            np.array(self.targets, dtype=np.int64),
            np.array(self.probs, dtype=np.float64),
            labels,
            failures,
            self.ids,
        )
