from __future__ import annotations

import json

import pytest

from save_odd.errors import SaveOddError
from save_odd.runtime import RuntimeConfig


def test_config_validates_properties():
    with pytest.raises(SaveOddError):
        RuntimeConfig(properties=("P<0.5 [ F<10 ",))
    assert RuntimeConfig.from_json(RuntimeConfig().to_json()) == RuntimeConfig()


def test_canonical_json_round_trip():
    cfg = RuntimeConfig(properties=('P<0.5 [ F<10 "f1" ]',), forgetting=0.9, seed=4)
    assert RuntimeConfig.from_json(cfg.to_json()) == cfg
    assert cfg.to_json() == RuntimeConfig.from_json(cfg.to_json()).to_json()


STORED = [
    ("not json", "{", "Expecting property name"),
    ("not a mapping", "[1]", "the configuration: Input should be a valid dictionary"),
    ("out of range", '{"alpha": -1}', "alpha: Input should be greater than or equal to 0"),
    ("unknown field", '{"wind": 3}', "wind: Extra inputs are not permitted"),
    ("bad literal", '{"engine": "prism"}', "engine: Input should be 'native' or 'storm'"),
]


@pytest.mark.parametrize(("what", "text", "why"), STORED, ids=[s[0] for s in STORED])
def test_invalid_stored_config_is_one_line(what, text, why):
    with pytest.raises(SaveOddError) as info:
        RuntimeConfig.from_json(text)
    message = str(info.value)
    assert message.startswith("stored runtime configuration is invalid: ")
    assert why in message and len(message.splitlines()) == 1


def test_a_stored_property_that_does_not_parse_names_the_position():
    with pytest.raises(SaveOddError, match="column"):
        RuntimeConfig.from_json('{"properties": ["P<0.5 [ F"]}')


def test_check_every_is_stored_with_the_rest():
    cfg = RuntimeConfig(check_every=2.5)
    assert RuntimeConfig.from_json(cfg.to_json()).check_every == 2.5
    assert RuntimeConfig().check_every == 0.0  # default: after every observation
    # a base stored before the field existed reads back as the default
    old = {k: v for k, v in json.loads(RuntimeConfig().to_json()).items() if k != "check_every"}
    assert RuntimeConfig.from_json(json.dumps(old)) == RuntimeConfig()


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ('{"check_every": -1}', "check_every: Input should be greater than or equal to 0"),
        ('{"check_every": "often"}', "check_every: Input should be a valid number"),
        ('{"check_every": Infinity}', "check_every: Input should be a finite number"),
    ],
)
def test_a_bad_stored_check_every_is_one_line(text, why):
    with pytest.raises(SaveOddError) as info:
        RuntimeConfig.from_json(text)
    assert why in str(info.value) and len(str(info.value).splitlines()) == 1
