from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import PropertyParseError
from save_odd.pctl import (
    And,
    BoolConst,
    Eventually,
    Globally,
    Label,
    Next,
    Not,
    Or,
    Property,
    Until,
    apply_bounds,
    format_state,
    labels_in,
    parse_bound,
    parse_bounds,
    parse_properties,
    parse_property,
    parse_state_formula,
)
from save_odd.pctl.ast import state_nodes, write_state
from save_odd.pctl.parser import MAX_NESTING, MAX_STEP_BOUND


@pytest.mark.parametrize(
    ("text", "path", "op", "bound"),
    [
        ('P<0.99 [ F<=50 "f1" ]', Eventually(Label("f1"), 50), "<", 0.99),
        ('P<=0.5 [ F<50 "f1" ]', Eventually(Label("f1"), 49), "<=", 0.5),
        ('P>0.1 [ F "f2" ]', Eventually(Label("f2")), ">", 0.1),
        ('P>=0.96 [ G<=50 !"f1" ]', Globally(Not(Label("f1")), 50), ">=", 0.96),
        ('P=? [ G "a" ]', Globally(Label("a")), None, None),
        ('P=? [ X "s3" ]', Next(Label("s3")), None, None),
        ('P=? [ "a" U<=3 "f1" ]', Until(Label("a"), Label("f1"), 3), None, None),
        ('P=? [ "a" U<3 "f1" ]', Until(Label("a"), Label("f1"), 2), None, None),
        ('P=? [ !"f2" U "f1" ]', Until(Not(Label("f2")), Label("f1")), None, None),
        ("P=?[F<50 s=f1]", Eventually(Label("f1"), 49), None, None),
        ("P=? [ F s!=s2 ]", Eventually(Not(Label("s2"))), None, None),
        ("P=? [ F ttc=short ]", Eventually(Label("ttc=short")), None, None),
        ("P=? [ F out_of_odd ]", Eventually(Label("out_of_odd")), None, None),
        ("P=? [ F true ]", Eventually(BoolConst(True)), None, None),
        ("P>=1 [ F<=0 false ]", Eventually(BoolConst(False), 0), ">=", 1.0),
        ('P<1e-3 [F<=2 "f1"]', Eventually(Label("f1"), 2), "<", 0.001),
    ],
)
def test_parses(text: str, path: object, op: str | None, bound: float | None) -> None:
    prop = parse_property(text)
    assert prop.path == path
    assert prop.op == op
    assert prop.bound == bound
    assert prop.text == text.strip()


def test_precedence_not_and_or() -> None:
    f = parse_state_formula('!"a" & "b" | "c" & !("d" | "e")')
    assert f == Or(
        And(Not(Label("a")), Label("b")), And(Label("c"), Not(Or(Label("d"), Label("e"))))
    )
    assert parse_state_formula('"a" | "b" | "c"') == Or(Or(Label("a"), Label("b")), Label("c"))


def test_until_binds_loosest() -> None:
    prop = parse_property('P=? [ "a" & !"f2" U<=5 "f1" | "f2" ]')
    assert prop.path == Until(And(Label("a"), Not(Label("f2"))), Or(Label("f1"), Label("f2")), 5)


def test_labels_in() -> None:
    prop = parse_property('P=? [ ("a" | !"b") U "f1" ]')
    assert labels_in(prop) == {"a", "b", "f1"}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('P<0.99 [ F<=50 "f1" ', "expected ']'"),
        ('P<1.5 [ F "f1" ]', "probability in [0, 1]"),
        ('P [ F "f1" ]', "'=?' or a bound"),
        ('P=? [ F<0 "f1" ]', "'<0'"),
        ('P=? [ F<=2.5 "f1" ]', "whole number"),
        ('P=? [ "a" ]', "'U'"),
        ('P=? [ F "f1" ] extra', "end of input"),
        ("P=? [ F # ]", "unexpected character '#'"),
        ('P=? [ F "" ]', "empty label"),
        ('Q=? [ F "f1" ]', "'P'"),
        ("", "'P'"),
        ('P=? [ F ( "a" ]', "expected ')'"),
        ("P=? [ F !]", "state formula"),
    ],
)
def test_errors_show_where(text: str, fragment: str) -> None:
    with pytest.raises(PropertyParseError, match="cannot parse") as info:
        parse_property(text)
    assert fragment in str(info.value)


def test_error_has_column() -> None:
    with pytest.raises(PropertyParseError, match="column 21"):
        parse_property('P<0.99 [ F<=50 "f1" ')


def test_never_eval() -> None:
    with pytest.raises(PropertyParseError):
        parse_property('P=? [ F __import__("os") ]')


def test_properties_file_lines_comments_semicolons() -> None:
    text = '// header\nP<0.99 [ F<=50 "f1" ]\n\nP<0.95 [ F<=50 "f2" ]; P=? [ X "s1" ] // trailing\n'
    props = parse_properties(text)
    assert [str(p) for p in props] == [
        'P<0.99 [ F<=50 "f1" ]',
        'P<0.95 [ F<=50 "f2" ]',
        'P=? [ X "s1" ]',
    ]


def test_properties_file_error_names_line() -> None:
    with pytest.raises(PropertyParseError, match="line 2"):
        parse_properties('P=? [ F "f1" ]\nP=? [ F ]\n')


def test_bounds_file() -> None:
    assert parse_bounds("<0.99\n// c\n\n<= 0.95\n>=0.96\n> .5\n") == [
        ("<", 0.99),
        ("<=", 0.95),
        (">=", 0.96),
        (">", 0.5),
    ]
    assert parse_bound(" <1 ") == ("<", 1.0)
    for bad in ["0.99", "<", "=0.5", "<1.5", "< x"]:
        with pytest.raises(PropertyParseError):
            parse_bound(bad)


def test_apply_bounds() -> None:
    props = parse_properties("P=?[F<50 s=f1]\nP=?[F<50 s=f2]\n")
    bounded = apply_bounds(props, parse_bounds("<0.99\n<0.95\n"))
    assert [str(p) for p in bounded] == ['P<0.99 [ F<=49 "f1" ]', 'P<0.95 [ F<=49 "f2" ]']
    with pytest.raises(PropertyParseError, match="1 bounds given for 2"):
        apply_bounds(props, [("<", 0.5)])


def test_property_validation() -> None:
    with pytest.raises(ValueError, match="together"):
        Property(Next(Label("a")), op="<")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Property(Next(Label("a")), op="<", bound=2.0)
    p = Property(Next(Label("a")))
    assert p.with_bound(">=", 0.2).is_upper is False
    assert p.with_bound("<", 0.2).is_upper is True
    assert p.query() == 'P=? [ X "a" ]'


_names = st.sampled_from(["f1", "f2", "s1", "ttc=short", "out_of_odd", "a b"])
_state = st.recursive(
    st.one_of(st.builds(Label, _names), st.builds(BoolConst, st.booleans())),
    lambda inner: st.one_of(
        st.builds(Not, inner), st.builds(And, inner, inner), st.builds(Or, inner, inner)
    ),
    max_leaves=8,
)
_bound = st.one_of(st.none(), st.integers(0, 100))
_path = st.one_of(
    st.builds(Next, _state),
    st.builds(Eventually, _state, _bound),
    st.builds(Globally, _state, _bound),
    st.builds(Until, _state, _state, _bound),
)


@settings(deadline=None)
@given(_path, st.sampled_from([None, "<", "<=", ">", ">="]), st.floats(0, 1))
def test_round_trip(path: object, op: str | None, level: float) -> None:
    prop = Property(path, op, None if op is None else level)  # type: ignore[arg-type]
    again = parse_property(str(prop))
    assert again.path == prop.path
    assert (again.op, again.bound) == (prop.op, prop.bound)


@settings(deadline=None)
@given(_state)
def test_state_round_trip(formula: object) -> None:
    assert parse_state_formula(format_state(formula)) == formula  # type: ignore[arg-type]


# -- hostile sizes: long chains, deep nesting, huge bounds --------------------------------------
LONG = 50_000


@pytest.mark.parametrize("op", ["|", "&"])
def test_long_flat_chains_parse_and_walk_without_recursion(op: str) -> None:
    text = f" {op} ".join(f'"s{i % 7}"' for i in range(LONG))
    prop = parse_property(f"P<0.5 [ F<=10 {text} ]")
    assert labels_in(prop) == {f"s{i}" for i in range(7)}
    assert sum(1 for _ in state_nodes(prop)) == 2 * LONG - 1
    assert format_state(prop.path.arg) == text  # type: ignore[union-attr]
    assert str(prop) == f"P<0.5 [ F<=10 ({text}) ]"


@pytest.mark.parametrize(
    ("opening", "closing"),
    [("(", ")"), ("!", ""), ("!(", ")"), ("(!", ")")],
)
@pytest.mark.parametrize("depth", [MAX_NESTING + 1, LONG])
def test_deep_nesting_is_refused_naming_the_limit(opening: str, closing: str, depth: int) -> None:
    levels = depth if len(opening) == 1 else depth // 2 + 1
    text = f'P<0.5 [ F {opening * levels}"f1"{closing * levels} ]'
    with pytest.raises(PropertyParseError, match=f"nesting deeper than {MAX_NESTING} levels") as e:
        parse_property(text)
    message = str(e.value)
    assert "MAX_NESTING" in message and len(message) < 400 and "\n" not in message


@pytest.mark.parametrize("opening", ["(", "!"])
def test_nesting_up_to_the_limit_parses(opening: str) -> None:
    closing = ")" if opening == "(" else ""
    formula = parse_state_formula(f'{opening * MAX_NESTING}"a"{closing * MAX_NESTING}')
    nots = sum(1 for node in state_nodes(formula) if isinstance(node, Not))
    assert nots == (MAX_NESTING if opening == "!" else 0)


def test_huge_step_bounds() -> None:
    prop = parse_property('P<0.5 [ F<=1000000000000 "f1" ]')
    assert prop.path.bound == 10**12  # type: ignore[union-attr]
    assert parse_property(f'P<0.5 [ F<={MAX_STEP_BOUND} "f1" ]').path.bound == MAX_STEP_BOUND  # type: ignore[union-attr]
    for digits in (str(MAX_STEP_BOUND + 1), "9" * 5000):
        with pytest.raises(PropertyParseError, match="above the limit of 1000000000000000000"):
            parse_property(f'P<0.5 [ F<={digits} "f1" ]')


def test_write_state_parenthesises_every_operand_on_request() -> None:
    formula = parse_state_formula('!"a" & ("b" | "c")')
    assert write_state(formula, str.upper) == "!A & (B | C)"
    assert write_state(formula, str.upper, parenthesise=True) == "(!(A)) & ((B) | (C))"
