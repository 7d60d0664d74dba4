from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.engine import DEFAULT_METHOD, CheckMethod
from save_odd.engine.method import DEFAULT_CONFIDENCE
from save_odd.errors import OptionError, SaveOddError


def test_default_is_the_native_point_check() -> None:
    m = CheckMethod()
    assert (m.engine, m.robust, m.confidence) == ("native", False, DEFAULT_CONFIDENCE)
    assert m == DEFAULT_METHOD and hash(m) == hash(DEFAULT_METHOD)
    assert CheckMethod(robust=True) != DEFAULT_METHOD


@pytest.mark.parametrize(
    ("method", "text"),
    [
        (CheckMethod(), "CheckMethod(engine='native')"),
        (CheckMethod(engine="storm"), "CheckMethod(engine='storm')"),
        (CheckMethod(robust=True), "CheckMethod(engine='native', robust=True, confidence=0.95)"),
        (
            CheckMethod(robust=True, confidence=0.9),
            "CheckMethod(engine='native', robust=True, confidence=0.9)",
        ),
        (
            CheckMethod(confidence=0.5),
            "CheckMethod(engine='native', robust=False, confidence=0.5)",
        ),
    ],
)
def test_repr_reads_as_the_configuration(method: CheckMethod, text: str) -> None:
    assert repr(method) == text


def test_to_dict() -> None:
    assert CheckMethod(robust=True, confidence=0.9).to_dict() == {
        "engine": "native",
        "robust": True,
        "confidence": 0.9,
    }


def test_frozen() -> None:
    m = CheckMethod()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.robust = True  # type: ignore[misc]


def test_numpy_confidence_is_kept_as_a_float() -> None:
    for value in (np.float64(0.9), np.float32(0.5)):
        m = CheckMethod(robust=True, confidence=value)  # type: ignore[arg-type]
        assert type(m.confidence) is float and m.confidence == float(value)
    assert CheckMethod(robust=True, confidence=0.9) == CheckMethod(
        robust=True, confidence=np.float64(0.9)
    )


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"engine": "prism"}, "unknown engine 'prism'; use native or storm"),
        ({"engine": None}, "unknown engine None"),
        ({"engine": "NATIVE"}, "unknown engine 'NATIVE'"),
        ({"robust": "yes"}, "robust must be True or False, got 'yes'"),
        ({"robust": 1}, "robust must be True or False, got 1"),
        ({"confidence": 0.0}, "confidence must be in (0, 1), got 0.0"),
        ({"confidence": 1.0}, "confidence must be in (0, 1), got 1.0"),
        ({"confidence": 1.5}, "confidence must be in (0, 1), got 1.5"),
        ({"confidence": -0.1}, "confidence must be in (0, 1), got -0.1"),
        ({"confidence": math.nan}, "confidence must be in (0, 1), got nan"),
        ({"confidence": math.inf}, "confidence must be in (0, 1), got inf"),
        ({"confidence": True}, "confidence must be in (0, 1), got True"),
        ({"confidence": "0.9"}, "confidence must be in (0, 1), got '0.9'"),
        (
            {"engine": "storm", "robust": True},
            "the robust check runs on the native engine only, not 'storm'",
        ),
    ],
)
def test_bad_methods_are_rejected(options: dict[str, object], message: str) -> None:
    with pytest.raises(OptionError) as caught:
        CheckMethod(**options)  # type: ignore[arg-type]
    assert isinstance(caught.value, SaveOddError)
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)


@settings(deadline=None)
@given(confidence=st.floats(allow_nan=True, allow_infinity=True), robust=st.booleans())
def test_confidence_is_accepted_exactly_inside_0_1(confidence: float, robust: bool) -> None:
    if 0.0 < confidence < 1.0:
        m = CheckMethod(robust=robust, confidence=confidence)
        assert m.confidence == confidence
        default = not robust and confidence == DEFAULT_CONFIDENCE
        shown = "" if default else f", robust={robust!r}, confidence={confidence!r}"
        assert repr(m) == f"CheckMethod(engine='native'{shown})"
    else:
        with pytest.raises(OptionError, match="confidence must be in"):
            CheckMethod(robust=robust, confidence=confidence)
