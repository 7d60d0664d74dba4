from __future__ import annotations

from save_odd.runtime import Decision
from save_odd.service.metrics import Metrics


def sample(m: Metrics, name: str, **labels: str) -> float:
    value = m.registry.get_sample_value(name, labels or None)
    return 0.0 if value is None else float(value)


def test_metrics_count_and_time():
    m = Metrics()
    ds = [
        Decision(1, 0.0, 0, "keep", latency_s=0.001),
        Decision(2, 1.0, 0, "adapt", latency_s=0.03),
        Decision(1, 0.0, 0, "replay", replayed=True),
    ]
    m.observed(ds, last_seq=2)
    m.checked(0.004)
    assert sample(m, "save_odd_observations_total") == 3
    assert sample(m, "save_odd_decisions_total", kind="adapt") == 1
    assert sample(m, "save_odd_decisions_total", kind="replay") == 1
    assert sample(m, "save_odd_loop_latency_seconds_count") == 2  # replays are not timed
    assert sample(m, "save_odd_loop_latency_seconds_bucket", le="0.002") == 1
    assert sample(m, "save_odd_model_check_seconds_count") == 1
    assert sample(m, "save_odd_last_seq") == 2
    assert b"save_odd_decisions_total" in m.text()


def test_two_registries_do_not_clash():
    a, b = Metrics(), Metrics()
    a.observed([Decision(1, 0.0, 0, "keep")], last_seq=1)
    assert sample(a, "save_odd_observations_total") == 1
    assert sample(b, "save_odd_observations_total") == 0
