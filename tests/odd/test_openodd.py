"""ASAM OpenODD 1.0 in and out: identical grids both ways, OpenODD's own evaluator agreeing
with the grid, and every construct SAVE cannot map named in one line."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import OddSpecError
from save_odd.odd import ODD
from save_odd.odd.openodd import is_openodd, openodd_document, openodd_text

openodd = pytest.importorskip("openodd")

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _same_grid(a: ODD, b: ODD) -> None:
    assert a.situation_ids() == b.situation_ids()
    assert a.situation_names() == b.situation_names()
    assert a.grid == b.grid
    assert a.attribute_names == b.attribute_names
    assert [x.values for x in a.attributes] == [x.values for x in b.attributes]


def _round_trip(odd: ODD, tmp_path: Path) -> ODD:
    path = tmp_path / "odd.openodd.yaml"
    path.write_text(openodd_text(odd.spec), encoding="utf-8")
    return ODD.from_yaml(path)


def _openodd_agrees(odd: ODD, text: str) -> None:
    """OpenODD's own three-valued evaluator says inside exactly for the grid's situations."""
    definition = openodd.load_openodd(text)
    inside = set(odd.situation_names())
    for combo in itertools.product(*(a.values for a in odd.attributes)):
        values = dict(zip(odd.attribute_names, combo, strict=True))
        name = ",".join(f"{k}={v}" for k, v in values.items())
        assert definition.evaluate(values).inside is (name in inside), name


@pytest.mark.parametrize("study", ["maritime", "driving"])
def test_case_studies_round_trip(tmp_path: Path, study: str) -> None:
    odd = ODD.from_yaml(EXAMPLES / study / "odd.yaml")
    back = _round_trip(odd, tmp_path)
    _same_grid(odd, back)
    assert back.spec == odd.spec  # bins, failures and out_of_odd ranges too
    _openodd_agrees(odd, openodd_text(odd.spec))


@pytest.mark.parametrize("study", ["maritime", "driving"])
def test_shipped_openodd_forms_are_the_export(study: str) -> None:
    odd = ODD.from_yaml(EXAMPLES / study / "odd.yaml")
    shipped = EXAMPLES / study / "odd.openodd.yaml"
    assert shipped.read_text(encoding="utf-8") == openodd_text(odd.spec)
    _same_grid(odd, ODD.from_yaml(shipped))


def test_out_of_odd_ranges_are_judged_by_openodd() -> None:
    odd = ODD.from_yaml(EXAMPLES / "maritime" / "odd.yaml")
    definition = openodd.load_openodd(openodd_text(odd.spec))
    base = {"density_a": "low", "density_b": "low", "ttc": "long"}
    assert definition.evaluate({**base, "count_a": 3.0}).inside
    assert not definition.evaluate({**base, "count_a": 11.0}).inside
    assert odd.classify({"count_a": 11, "count_b": 1, "ttc_s": 500}).reason is not None


_WORD = st.text("abcdefghij_", min_size=1, max_size=6).filter(lambda w: w[0] != "_")


@st.composite
def _odds(draw: st.DrawFn) -> dict[str, object]:
    n = draw(st.integers(1, 3))
    names = draw(st.lists(_WORD, min_size=n, max_size=n, unique=True))
    attributes = []
    for name in names:
        values = draw(
            st.lists(
                st.one_of(_WORD, st.sampled_from(["yes", "no", "true", "1", "0.5", "null"])),
                min_size=1,
                max_size=4,
                unique=True,
            )
        )
        entry: dict[str, object] = {"name": name, "values": values}
        if len(values) > 1 and draw(st.booleans()):
            entry["bins"] = {"observe": f"{name}_x", "edges": list(range(len(values) - 1))}
        if draw(st.booleans()):
            entry["ordered"] = True
        attributes.append(entry)
    exclude = []
    for _ in range(draw(st.integers(0, 3))):
        chosen = draw(st.lists(st.sampled_from(attributes), min_size=1, max_size=n, unique_by=id))
        exclude.append({a["name"]: draw(st.sampled_from(a["values"])) for a in chosen})  # type: ignore[index]
    out = {"q": [0.0, float(draw(st.integers(1, 50)))]} if draw(st.booleans()) else {}
    return {
        "name": draw(st.sampled_from(["t", "my odd", "odd-1"])),
        "attributes": attributes,
        "exclude": exclude,
        "failures": {"f1": "one", "crash": ""},
        "out_of_odd": out,
    }


@settings(deadline=None, max_examples=60)
@given(_odds())
def test_generated_odds_round_trip(data: dict[str, object]) -> None:
    try:
        odd = ODD.from_dict(data)
    except OddSpecError:  # every combination excluded: no ODD to write
        return
    text = openodd_text(odd.spec)
    back = ODD.from_yaml_string(text, source="gen.openodd.yaml")
    _same_grid(odd, back)
    assert back.spec.exclude == odd.spec.exclude
    assert back.spec == odd.spec
    _openodd_agrees(odd, text)


def test_detected_by_content() -> None:
    assert is_openodd(openodd_document(ODD.from_yaml(EXAMPLES / "maritime" / "odd.yaml").spec))
    assert not is_openodd({"name": "x", "attributes": []})


FOREIGN = """\
TAXONOMY:
  environment:
    rain: [none, light, heavy]
    fog: boolean
  speed: float velocity
MODULES:
  city:
    INCLUDE_AND:
      environment.rain: [none, light]
      speed: "[0 .. 50]"
    EXCLUDE_OR:
      foggy_rain: true
  foggy_rain:
    INCLUDE_AND: {environment.fog: true, environment.rain: light}
"""


def test_foreign_document_maps_restrictions_to_exclusions() -> None:
    odd = ODD.from_yaml_string(FOREIGN, source="city.yaml")
    assert odd.attribute_names == ("environment_rain", "environment_fog")
    assert odd.name == "city"
    assert odd.spec.out_of_odd == {"speed": (0.0, 50.0)}
    names = odd.situation_names()
    assert names == [
        "environment_rain=none,environment_fog=false",
        "environment_rain=none,environment_fog=true",
        "environment_rain=light,environment_fog=false",
    ]
    definition = openodd.load_openodd(FOREIGN)
    for rain, fog in itertools.product(["none", "light", "heavy"], ["false", "true"]):
        inside = definition.evaluate({"environment.rain": rain, "environment.fog": fog}).inside
        assert inside is (f"environment_rain={rain},environment_fog={fog}" in names)


@pytest.mark.parametrize(
    ("text", "construct"),
    [
        ("TAXONOMY: {a: [x, y]}\nFOO: 1\n", "FOO"),
        (
            "TAXONOMY: {a: [x, y], b: [u, v]}\nMODULES: {r: {INCLUDE_OR: {a: x, b: u}}}\n",
            "INCLUDE_OR",
        ),
        (
            "TAXONOMY: {a: [x, y], q: float}\nMODULES: {r: {EXCLUDE_AND: {q: '[0 .. 1]'}}}\n",
            "numeric",
        ),
        ("TAXONOMY: {a: [x, y]}\nMODULES: {r: {INCLUDE_AND: {a: z}}}\n", "no literal z"),
        ("TAXONOMY: {q: float}\n", "no categorical"),
        (
            "TAXONOMY: {a: [x, y]}\nMODULES:\n"
            "  r: {INCLUDE_AND: {a: [x]}, TITLE: t, ACTIVE: false}\n",
            "ACTIVE",
        ),
        ("TAXONOMY: {a: [x]}\nMODULES: {r: {EXCLUDE_AND: {a: x}}}\n", "every combination"),
        (
            "TAXONOMY: {a: [x, y]}\nMODULES:\n"
            "  r: {METADATA: {save_odd: {bins: {zz: {}}}}, INCLUDE_AND: {a: x}}\n",
            "zz",
        ),
        (
            "TAXONOMY: {a: [x, y], b: [u, v]}\nMODULES:\n"
            "  r: {INCLUDE_AND: {a: x}, EXCLUDE_OR: {m: true}}\n"
            "  m: {INCLUDE_AND: {a: x}, EXCLUDE_AND: {b: u}}\n",
            "one INCLUDE_AND",
        ),
        ("- just a list\n", "expected a mapping"),
    ],
)
def test_unmappable_constructs_are_one_line(tmp_path: Path, text: str, construct: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(OddSpecError) as info:
        ODD.from_yaml(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert construct in message, message
