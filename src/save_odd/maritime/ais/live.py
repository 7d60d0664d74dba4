"""The live AIS monitor: NMEA as it arrives to one own ship's situation at every step."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import AisError, OddSpecError
from save_odd.maritime.ais.clean import DEFAULT_MAX_SPEED_KN
from save_odd.maritime.ais.nmea import NmeaItem, NmeaRecords, decode_lines
from save_odd.maritime.ais.situations import SituationConfig
from save_odd.maritime.ais.tracks import DEFAULT_MAX_GAP_S, KNOT_MS, check_step
from save_odd.odd import ODD
from save_odd.odd.situation import OutOfOdd

__all__ = [
    "LiveConfig",
    "LiveCounts",
    "LiveTracker",
    "StepRow",
    "observed_names",
    "track_lines",
]

_EARTH_M_PER_DEG = 6_371_008.8 * math.pi / 180.0
_FIELDS = ("mmsi", "t", "lat", "lon", "sog", "cog", "heading", "line")


@dataclass(frozen=True)
class LiveConfig:
    """What the live monitor tracks and how long it waits before it classifies a step.

    The monitor classifies the step at time ``T`` (a multiple of ``step_s``, Unix time) once the
    stream has reached ``T + lag_s``, from the reports of ``[T - history_s, T + lag_s]``, with
    the functions of the offline pipeline (``save-odd ais``). A vessel's position at ``T``
    depends on its reports up to its first one after ``T``, which may come as late as
    ``max_gap_s`` later (a longer silence ends the track), so the default lag and history are
    ``max_gap_s + 2 * step_s``: then a step comes out as offline, on a whole file, has it.

    Attributes:
        own_mmsi: The own ship.
        step_s: Time step, seconds.
        lag_s: How far the stream must be past a step before it is classified (None: default).
        history_s: How far back the reports of a step reach (None: default).
        max_gap_s: Silence that splits a track (as offline).
        max_speed_kn: Faster moves are jumps (as offline).
        situation: Perception range and failure thresholds (as offline).
    """

    own_mmsi: int
    step_s: float = 60.0
    lag_s: float | None = None
    history_s: float | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S
    max_speed_kn: float = DEFAULT_MAX_SPEED_KN
    situation: SituationConfig = field(default_factory=SituationConfig)

    def __post_init__(self) -> None:
        check_step(self.step_s, "step")
        if not 0 < self.own_mmsi < 1 << 30:
            raise AisError(f"mmsi must be a positive AIS identifier, got {self.own_mmsi}")
        for name in ("lag_s", "history_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise AisError(f"{name} must be a non-negative number of seconds, got {value!r}")
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0):
            raise AisError(f"max_gap_s must be a positive number, got {self.max_gap_s!r}")

    @property
    def lag(self) -> float:
        """The lag in force, seconds."""
        return self.max_gap_s + 2 * self.step_s if self.lag_s is None else float(self.lag_s)

    @property
    def history(self) -> float:
        """The history in force, seconds."""
        return self.max_gap_s + 2 * self.step_s if self.history_s is None else self.history_s

    @property
    def reach_m(self) -> float:
        """Farthest a vessel's report can lie from where the vessel is at a step, metres.

        Consecutive reports of a track are at most ``max_gap_s`` apart and reached at most at
        ``max_speed_kn`` (else the track splits); dead reckoning goes half a step at the same
        speed; 1 % and 1 km cover the sphere-versus-ellipsoid and interpolation differences.
        """
        v = self.max_speed_kn * KNOT_MS
        return 1.01 * v * max(self.max_gap_s, self.step_s / 2.0) + 1000.0


@dataclass(frozen=True)
class StepRow:
    """The own ship's situation at one step, as the offline traces would have it.

    Attributes:
        k: Step index (``t = k * step_s``).
        t: Unix time of the step, seconds.
        mmsi: The own ship.
        values: The ODD's observed quantities (``count_a``, ``count_b``, ``ttc_s``...).
        failure: ``f1``, ``f2`` or None.
        situation: Situation id (None out of the ODD).
        name: Situation name (None out of the ODD).
        reason: Why the step is out of the ODD (None inside).
        episode: The step where this row's episode began (a failure or a gap ends one).
        continues: The row continues the close-quarters event of the step before; the offline
            traces drop such rows, so it is not fed to the loop.
        extra: Position, speed, course, the nearest target, its range and encounter.
    """

    k: int
    t: float
    mmsi: int
    values: Mapping[str, float]
    failure: str | None
    situation: str | None
    name: str | None
    reason: str | None
    episode: int
    continues: bool = False
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (an infinite TTC is null: no target on a collision course)."""

        def finite(x: Any) -> Any:
            return x if not isinstance(x, float) or math.isfinite(x) else None

        return {
            "t": self.t,
            "time": _iso(self.t),
            "k": self.k,
            "mmsi": self.mmsi,
            "situation": self.situation,
            "name": self.name,
            "out_of_odd": self.reason,
            "failure": self.failure,
            "values": {k: finite(v) for k, v in self.values.items()},
            "episode": self.episode,
            "continues": self.continues,
            **{k: finite(v) for k, v in self.extra.items()},
        }


@dataclass
class LiveCounts:
    """What the monitor read and made (mutable counters).

    Attributes:
        lines: NMEA messages and undecodable lines seen.
        positions: Timed position reports kept.
        garbage: Undecodable lines, position reports without a time or with an impossible one,
            sentences whose checksum does not match.
        bad_checksum: Sentences whose checksum does not match (counted in ``garbage``).
        other: Messages that are not vessel positions (static messages included).
        late: Reports older than the window of every step still to classify (dropped).
        steps: Steps classified with the own ship present.
        out_of_odd: Of these, steps out of the ODD.
        failures: Of these, steps with a failure.
    """

    lines: int = 0
    positions: int = 0
    garbage: int = 0
    bad_checksum: int = 0
    other: int = 0
    late: int = 0
    steps: int = 0
    out_of_odd: int = 0
    failures: int = 0

    def as_dict(self) -> dict[str, int]:
        """Plain data for JSON."""
        return dict(vars(self))


def _iso(t: float) -> str:
    from datetime import UTC, datetime

    return datetime.fromtimestamp(t, tz=UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def observed_names(odd: ODD) -> tuple[str, ...]:
    """The quantities the ODD classifies from, which AIS observations must provide.

    Raises:
        OddSpecError: The ODD observes something AIS traces do not have, or lacks f1, f2.
    """
    from save_odd.maritime.ais.situations import OBSERVATION_COLUMNS

    names = [a.bins.observe for a in odd.attributes if a.bins is not None]
    names += [k for k in odd.spec.out_of_odd if k not in names]
    bad = [n for n in names if n not in OBSERVATION_COLUMNS]
    plain = [a.name for a in odd.attributes if a.bins is None]
    if bad or plain or not {"f1", "f2"} <= set(odd.failures):
        raise OddSpecError(
            f"ODD {odd.name!r} does not fit AIS observations: it must bin quantities among "
            f"{list(OBSERVATION_COLUMNS)} (unknown {bad + plain}) and declare failures f1, f2 "
            f"(has {list(odd.failures)})"
        )
    return tuple(names)


class LiveTracker:
    """Tracks every vessel of a stream and classifies the own ship's situation at each step.

    Feed it decoded NMEA (:func:`~save_odd.maritime.ais.nmea.decode_lines`) with :meth:`feed`;
    it returns the rows of the steps that became ready; :meth:`finish` classifies the rest at
    the end of the stream. Each step runs the offline pipeline's own functions
    (:func:`~save_odd.maritime.ais.pipeline.resampled_steps`,
    :func:`~save_odd.maritime.ais.situations.observe` with the own ship named,
    :func:`~save_odd.maritime.ais.traces.failure_continues` and the ODD's ``classify``) on the
    step's window, restricted to the vessels that can come within perception range of the own
    ship (a bound that cannot change the result: :attr:`LiveConfig.reach_m`).

    Args:
        config: Own ship, step, lag.
        odd: The ODD that classifies the observations.
    """

    def __init__(self, config: LiveConfig, odd: ODD) -> None:
        self.config = config
        self.odd = odd
        self.names = observed_names(odd)
        self.counts = LiveCounts()
        self.ship_types: dict[int, int] = {}
        self.watermark: float | None = None
        self.next_k: int | None = None
        self._cols: dict[str, npt.NDArray[Any]] = {
            f: np.empty(0, dtype=np.int64 if f in ("mmsi", "line") else np.float64) for f in _FIELDS
        }
        self._new: list[tuple[int, float, float, float, float, float, float, int]] = []
        self._prev: tuple[int, bool, bool] | None = None  # k, failed, fed-row failed
        self._episode = 0

    # -- input --------------------------------------------------------------------------------
    def feed(self, item: NmeaItem) -> list[StepRow]:
        """Take one decoded message; return the rows of the steps it made ready."""
        self.counts.lines += 1
        if item.ship_type is not None:
            self.ship_types[item.mmsi] = item.ship_type
        if item.kind != "position":
            if item.kind in ("garbage", "untimed", "bad_time", "bad_checksum"):
                self.counts.garbage += 1
                self.counts.bad_checksum += item.kind == "bad_checksum"
            else:
                self.counts.other += 1
            return []
        t = item.time_s
        step = self.config.step_s
        if self.next_k is not None and t < self.next_k * step - self.config.history:
            self.counts.late += 1
            return []
        self.counts.positions += 1
        self._new.append((item.mmsi, t, *item.values, item.line))
        if self.next_k is None:
            self.next_k = math.ceil((t - step / 2.0) / step)
        self.watermark = t if self.watermark is None else max(self.watermark, t)
        rows: list[StepRow] = []
        while self.next_k * step + self.config.lag <= self.watermark:
            rows += self.classify(self.next_k)
            self.next_k += 1
        return rows

    def finish(self) -> list[StepRow]:
        """Classify every step left, up to the last one a report reaches (end of the stream)."""
        if self.next_k is None or self.watermark is None:
            return []
        step = self.config.step_s
        last = math.floor((self.watermark + step / 2.0) / step)
        rows: list[StepRow] = []
        while self.next_k <= last:
            rows += self.classify(self.next_k)
            self.next_k += 1
        return rows

    # -- one step -----------------------------------------------------------------------------
    def _window(self, t0: float, t1: float) -> dict[str, npt.NDArray[Any]]:
        if self._new:
            arr = np.array(self._new, dtype=np.float64)
            self._new.clear()
            for j, f in enumerate(_FIELDS):
                col = arr[:, j].astype(self._cols[f].dtype)
                self._cols[f] = np.concatenate([self._cols[f], col])
        keep = self._cols["t"] >= t0
        if not keep.all():
            self._cols = {f: c[keep] for f, c in self._cols.items()}
        inside = self._cols["t"] <= t1
        return {f: c[inside] for f, c in self._cols.items()}

    def _near(self, w: dict[str, npt.NDArray[Any]]) -> npt.NDArray[np.bool_]:
        """Reports of the vessels that may come within perception range of the own ship."""
        own: npt.NDArray[np.bool_] = w["mmsi"] == self.config.own_mmsi
        lat, lon = w["lat"], w["lon"]
        ok = np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180)
        olat, olon = lat[own & ok], lon[own & ok]
        if len(olat) == 0:
            return np.asarray(own, dtype=bool)
        reach = self.config.situation.perception_range_m + 2 * self.config.reach_m
        dlat = reach / _EARTH_M_PER_DEG
        top = max(abs(float(olat.min())), abs(float(olat.max()))) + dlat
        dlon = dlat / math.cos(math.radians(min(top, 89.0)))
        if top >= 89.0 or float(olon.min()) - dlon < -180 or float(olon.max()) + dlon > 180:
            return np.ones(len(lat), dtype=bool)  # near a pole or the antimeridian: all
        box: npt.NDArray[np.bool_] = (
            (lat >= olat.min() - dlat)
            & (lat <= olat.max() + dlat)
            & (lon >= olon.min() - dlon)
            & (lon <= olon.max() + dlon)
        )
        near: npt.NDArray[np.bool_] = np.isin(w["mmsi"], np.unique(w["mmsi"][box & ok])) | own
        return near

    def classify(self, k: int) -> list[StepRow]:
        """The own ship's rows at step ``k`` (none when it has no position then)."""
        from save_odd.maritime.ais.pipeline import resampled_steps
        from save_odd.maritime.ais.readers import nmea_reports
        from save_odd.maritime.ais.situations import observe
        from save_odd.maritime.ais.traces import failure_continues

        cfg = self.config
        t = k * cfg.step_s
        w = self._window(t - cfg.history, t + cfg.lag)
        if not (w["mmsi"] == cfg.own_mmsi).any():
            return []
        near = self._near(w)
        w = {f: c[near] for f, c in w.items()}
        rec = NmeaRecords(
            rows=w["line"].tolist(),
            mmsi=w["mmsi"].tolist(),
            time_s=w["t"].tolist(),
            lat=w["lat"].tolist(),
            lon=w["lon"].tolist(),
            sog=w["sog"].tolist(),
            cog=w["cog"].tolist(),
            heading=w["heading"].tolist(),
            ship_types=self.ship_types,
        )
        steps = resampled_steps(
            nmea_reports(rec, "live"),
            step_s=cfg.step_s,
            max_gap_s=cfg.max_gap_s,
            max_speed_kn=cfg.max_speed_kn,
        ).steps
        steps = steps.loc[steps["k"].to_numpy() == k]
        if not (steps["mmsi"].to_numpy() == cfg.own_mmsi).any():
            return []
        obs = observe(steps.reset_index(drop=True), cfg.situation, own_mmsi=[cfg.own_mmsi])
        rows: list[StepRow] = []
        for rec_row in obs.to_dict("records"):
            failed = rec_row["failure"] != ""
            if self._prev is None:
                cont, new_episode = False, True
            else:
                pk, pfail, pfed_fail = self._prev
                cont = bool(
                    failure_continues(
                        np.zeros(2, dtype=np.int64),
                        np.array([pk, k], dtype=np.int64),
                        np.array([pfail, failed]),
                    )[1]
                )
                new_episode = k != pk + 1 or pfed_fail
            if new_episode and not cont:
                self._episode = k
            fed_fail = failed if not cont else (self._prev[2] if self._prev else False)
            self._prev = (k, failed, fed_fail)
            rows.append(self._row(k, t, {str(c): v for c, v in rec_row.items()}, cont))
        return rows

    def _row(self, k: int, t: float, r: Mapping[str, Any], cont: bool) -> StepRow:
        values = {n: float(r[n]) for n in self.names}
        failure = str(r["failure"]) or None
        try:
            verdict = self.odd.classify(values)
        except OddSpecError as exc:  # cannot happen with observed_names checked
            raise AisError(str(exc)) from None
        out = isinstance(verdict, OutOfOdd)
        self.counts.steps += 1
        self.counts.out_of_odd += out
        self.counts.failures += failure is not None
        extra = {
            key: (r[key].item() if hasattr(r[key], "item") else r[key])
            for key in ("lat", "lon", "sog", "cog", "nearest_mmsi", "range_m", "encounter")
        }
        return StepRow(
            k=k,
            t=t,
            mmsi=int(r["mmsi"]),
            values=values,
            failure=failure,
            situation=None if isinstance(verdict, OutOfOdd) else verdict.id,
            name=None if isinstance(verdict, OutOfOdd) else verdict.name,
            reason=verdict.reason if isinstance(verdict, OutOfOdd) else None,
            episode=self._episode,
            continues=cont,
            extra=extra,
        )


def track_lines(
    lines: Iterable[bytes],
    tracker: LiveTracker,
    on_item: Callable[[NmeaItem], None] | None = None,
) -> Iterator[StepRow]:
    """The rows of a whole stream of NMEA lines, as soon as each step is ready."""
    for item in decode_lines(lines):
        if on_item is not None:
            on_item(item)
        yield from tracker.feed(item)
    yield from tracker.finish()
