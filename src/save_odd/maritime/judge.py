"""The project's COLREGs judge: did own ship do its duty in each encounter (rules 13-17)?

It judges tracks (positions, headings, speeds over time) from own ship's point of view, with
the encounter classification of :mod:`save_odd.maritime.colregs`. An *encounter* with a target
holds while a risk of collision exists (closing, TCPA within :data:`RISK_TCPA_S`, DCPA under
:data:`RISK_DCPA_M`), gaps shorter than :data:`MIN_ENCOUNTER_S` bridged; its kind and own
ship's role are those the classification first gives for :data:`MIN_ENCOUNTER_S` on end (a
duty, once it arises, does not change as the ships manoeuvre). Then:

- give-way in a head-on (rule 14) or crossing (rule 15) encounter: within
  :data:`ACTION_WINDOW_S` of the onset, own ship alters course to starboard by at least
  :data:`SUBSTANTIAL_DEG` (rule 16: early and substantial) or slows by
  :data:`SUBSTANTIAL_SLOWDOWN`; an alteration to port of that size before the closest point is
  a breach (rule 14: each alters to starboard; rule 15: avoid crossing ahead);
- overtaking (rule 13): the same action window, an alteration to either side or a slowdown;
- stand-on (rule 17): own ship keeps course (within :data:`KEEP_DEG`) and speed (within
  :data:`KEEP_SPEED`) until the encounter ends or TCPA falls under
  :data:`STAND_ON_FREE_TCPA_S`, when rule 17(a)(ii)/(b) lets it act alone.

The thresholds follow the commonocean-rules defaults where they say the same thing (20° a
significant alteration, 10° a kept course, 7 minutes a horizon, 2 minutes to act) so that the
two judges differ in their encounter geometry, not in their numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray

from save_odd.maritime.colregs import (
    KIND_CROSSING,
    KIND_HEAD_ON,
    KIND_NAMES,
    KIND_NONE,
    KIND_OVERTAKING,
    ROLE_GIVE_WAY,
    ROLE_STAND_ON,
    classify_encounters,
)
from save_odd.maritime.cpa import cpa

__all__ = [
    "ACTION_WINDOW_S",
    "COLREGS_FAILURE",
    "JUDGE_NAME",
    "KEEP_DEG",
    "KEEP_SPEED",
    "MIN_ENCOUNTER_S",
    "RISK_DCPA_M",
    "RISK_TCPA_S",
    "STAND_ON_FREE_TCPA_S",
    "SUBSTANTIAL_DEG",
    "SUBSTANTIAL_SLOWDOWN",
    "EncounterTracks",
    "JudgedEncounter",
    "Verdict",
    "Violation",
    "judge_tracks",
]

JUDGE_NAME = "save-odd colregs"
"""The ``colregs.judge`` of a verdict by this module."""
COLREGS_FAILURE = "colregs"
"""The failure name a user puts in an ODD's ``failures`` for a COLREGs breach by the MASS."""
RISK_TCPA_S = 420.0
"""Risk of collision only within this time to the closest point (7 minutes)."""
RISK_DCPA_M = 500.0
"""Risk of collision only when the closest point on current courses is nearer than this."""
MIN_ENCOUNTER_S = 60.0
"""An encounter must hold this long (shorter runs are classification flicker)."""
ACTION_WINDOW_S = 120.0
"""A give-way ship must have acted this long after the onset."""
SUBSTANTIAL_DEG = 20.0
"""An alteration of course of at least this much is readily apparent (rule 8(b), 16)."""
SUBSTANTIAL_SLOWDOWN = 0.5
"""Slowing to this fraction of the onset speed or below is a substantial action too."""
KEEP_DEG = 10.0
"""A stand-on ship keeps its course within this (rule 17(a)(i))."""
KEEP_SPEED = 0.2
"""... and its speed within this fraction."""
STAND_ON_FREE_TCPA_S = 120.0
"""Below this TCPA a stand-on ship may act alone (rule 17(a)(ii), (b))."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EncounterTracks:
    """Tracks of own ship (column 0) and its targets, on a common time grid.

    Attributes:
        t: Times, seconds, (T,).
        x: East positions, metres, (T, ships).
        y: North positions, metres, (T, ships).
        heading: Courses, radians clockwise from north, (T, ships).
        speed: Speeds, m/s, (T, ships).
        length: Lengths, metres, (ships,).
        names: Ship names (own first).
        valid: Where each ship's state is known, (T, ships) (AIS tracks start and end).
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    speed: FloatArray
    length: FloatArray
    names: tuple[str, ...]
    valid: NDArray[np.bool_] | None = field(default=None)

    def known(self) -> NDArray[np.bool_]:
        """``valid``, or everywhere True."""
        return np.ones(self.x.shape, dtype=bool) if self.valid is None else self.valid


@dataclass(frozen=True)
class Violation:
    """A breach of a rule by own ship.

    Attributes:
        rule: ``rule 13``... ``rule 17``.
        target: The other ship.
        time_s: When it became a breach.
        encounter: ``head-on give-way``, ``crossing stand-on``...
        detail: What own ship did or failed to do.
    """

    rule: str
    target: str
    time_s: float
    encounter: str
    detail: str

    def to_dict(self) -> dict[str, object]:
        """JSON form: the fields, the time to a tenth of a second."""
        return {**asdict(self), "time_s": round(self.time_s, 1)}


@dataclass(frozen=True)
class JudgedEncounter:
    """One encounter found, with its rule and whether own ship kept it."""

    target: str
    kind: str
    role: str
    start_s: float
    end_s: float
    rule: str
    violation: Violation | None


@dataclass(frozen=True)
class Verdict:
    """All encounters of a run and the breaches among them."""

    judge: str
    encounters: tuple[JudgedEncounter, ...]

    @property
    def violations(self) -> tuple[Violation, ...]:
        """The breaches, in time order."""
        found = [e.violation for e in self.encounters if e.violation is not None]
        return tuple(sorted(found, key=lambda v: v.time_s))

    def to_dict(self) -> dict[str, object]:
        """JSON form: the judge and the violations."""
        return {"judge": self.judge, "violations": [v.to_dict() for v in self.violations]}


_RULE = {KIND_HEAD_ON: "rule 14", KIND_CROSSING: "rule 15", KIND_OVERTAKING: "rule 13"}


def _episodes(code: NDArray[np.int16], min_steps: int) -> list[tuple[int, int]]:
    """``[start, end)`` of each encounter (``code >= 0``: risk; its kind and role).

    Gaps under ``min_steps`` are bridged; an encounter starts where one code first holds
    ``min_steps`` steps on end.
    """
    risk = code >= 0
    out: list[tuple[int, int]] = []
    i, n = 0, code.size
    while i < n:
        if not risk[i]:
            i += 1
            continue
        end, quiet = i, 0
        while end < n and quiet < min_steps:
            quiet = 0 if risk[end] else quiet + 1
            end += 1
        end -= quiet
        start = next(
            (
                k
                for k in range(i, end - min_steps + 1)
                if (code[k : k + min_steps] == code[k]).all()
            ),
            None,
        )
        if start is not None:
            out.append((start, end))
        i = end + quiet
    return out


def _turn_deg(h: FloatArray, i0: int) -> FloatArray:
    """Cumulative course change from step ``i0``, degrees (positive: to starboard)."""
    step = (np.diff(h[i0:]) + math.pi) % (2 * math.pi) - math.pi
    out: FloatArray = np.degrees(np.concatenate([[0.0], np.cumsum(step)]))
    return out


def _judge_run(
    tr: EncounterTracks, j: int, kind: int, role: int, a: int, b: int
) -> JudgedEncounter:
    t, h, s = tr.t, tr.heading[:, 0], tr.speed[:, 0]
    name = tr.names[j]
    label = f"{KIND_NAMES[kind]} {'give-way' if role == ROLE_GIVE_WAY else 'stand-on'}"
    reach = max(b, int(np.searchsorted(t, t[a] + ACTION_WINDOW_S, side="right")))
    turn = _turn_deg(h, a)[: reach - a]
    speed0 = max(float(s[a]), 1e-6)
    slowed = s[a:reach] / speed0 <= SUBSTANTIAL_SLOWDOWN
    rule = "rule 17" if role == ROLE_STAND_ON else _RULE[kind]
    violation: Violation | None = None
    if role == ROLE_GIVE_WAY:
        window = t[a:reach] - t[a] <= ACTION_WINDOW_S
        if kind == KIND_OVERTAKING:
            acted = (np.abs(turn) >= SUBSTANTIAL_DEG) | slowed
        else:
            acted = (turn >= SUBSTANTIAL_DEG) | slowed
            port = np.flatnonzero(turn <= -SUBSTANTIAL_DEG)
            if port.size:
                violation = Violation(
                    rule, name, float(t[a + port[0]]), label, "altered course to port"
                )
        if violation is None and not (acted & window).any():
            when = float(min(t[a] + ACTION_WINDOW_S, t[reach - 1]))
            violation = Violation(
                rule, name, when, label, "no substantial action within the action window"
            )
    else:
        r = np.stack([tr.x[a:b, j] - tr.x[a:b, 0], tr.y[a:b, j] - tr.y[a:b, 0]], axis=-1)
        v = np.stack(
            [
                tr.speed[a:b, j] * np.sin(tr.heading[a:b, j]) - s[a:b] * np.sin(h[a:b]),
                tr.speed[a:b, j] * np.cos(tr.heading[a:b, j]) - s[a:b] * np.cos(h[a:b]),
            ],
            axis=-1,
        )
        tcpa, _ = cpa(r, v)
        bound = tcpa >= STAND_ON_FREE_TCPA_S
        turn = turn[: b - a]
        changed = (np.abs(turn) > KEEP_DEG) | (np.abs(s[a:b] / speed0 - 1.0) > KEEP_SPEED)
        bad = np.flatnonzero(bound & changed)
        if bad.size:
            violation = Violation(
                rule,
                name,
                float(t[a + bad[0]]),
                label,
                "changed course or speed while bound to stand on",
            )
    return JudgedEncounter(name, KIND_NAMES[kind], label.split()[-1], float(t[a]), float(t[b - 1]),
                           rule, violation)  # fmt: skip


def judge_tracks(tracks: EncounterTracks, *, targets: Sequence[int] | None = None) -> Verdict:
    """Judge own ship (column 0) against each target (rules 13-17, see the module).

    Args:
        tracks: The tracks.
        targets: Columns to judge against (default: all but own ship).

    Returns:
        The encounters found and own ship's breaches.
    """
    tr = tracks
    known = tr.known()
    own_xy = np.stack([tr.x[:, 0], tr.y[:, 0]], axis=-1)
    cog = np.degrees(tr.heading[:, 0])
    dt = float(np.median(np.diff(tr.t))) if tr.t.size > 1 else 1.0
    min_steps = max(1, math.ceil(MIN_ENCOUNTER_S / dt))
    found: list[JudgedEncounter] = []
    for j in targets if targets is not None else range(1, tr.x.shape[1]):
        xy = np.stack([tr.x[:, j], tr.y[:, j]], axis=-1)
        kind, role = classify_encounters(
            own_xy, tr.speed[:, 0], cog, xy, tr.speed[:, j], np.degrees(tr.heading[:, j]),
            max_range=RISK_TCPA_S * 40.0,
        )  # fmt: skip
        vo = np.stack([np.sin(tr.heading[:, 0]), np.cos(tr.heading[:, 0])], -1) * tr.speed[:, :1]
        vt = (
            np.stack([np.sin(tr.heading[:, j]), np.cos(tr.heading[:, j])], -1)
            * tr.speed[:, j : j + 1]
        )
        tcpa, dcpa = cpa(xy - own_xy, vt - vo)
        risk = (kind != KIND_NONE) & (tcpa <= RISK_TCPA_S) & (dcpa < RISK_DCPA_M)
        risk &= known[:, 0] & known[:, j]
        code = np.where(risk, kind.astype(np.int16) * 4 + role, -1)
        for a, b in _episodes(code, min_steps):
            c = int(code[a])
            found.append(_judge_run(tr, j, c // 4, c % 4, a, b))
    found.sort(key=lambda e: e.start_s)
    return Verdict(JUDGE_NAME, tuple(found))
