from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.cli.app import fail, run_app
from save_odd.errors import DependencyNotInstalled, SaveOddError
from save_odd.scg import AugmentedSCG

NAMES = ["[bold]a", "[/x]b", ":smile: [red]c"]
PROP = 'P<0.2 [ F<=2 "f1" ]'


@pytest.fixture
def odd_scg(tmp_path: Path, small_scg: AugmentedSCG) -> Path:
    """The small SCG in a file, with situation names that rich would read as markup."""
    folder = tmp_path / "[storm] ["
    folder.mkdir()
    path = folder / "x] [bold].json"  # "[storm] [/x] [bold].json" below tmp_path
    scg = AugmentedSCG.from_matrix(
        small_scg.dense_matrix(), states=list(small_scg.states), failures=["f1", "f2"], names=NAMES
    )
    scg.save(path)
    return path


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


@pytest.mark.parametrize("name", ["[/x].json", "[storm].json", "[bold]x.json", "a [/] b.json"])
def test_error_messages_keep_brackets(
    tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / name
    assert run_app(["show", str(missing)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("error: ") and str(missing) in line


def test_unparsable_property_is_shown_whole(
    odd_scg: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(["check", str(odd_scg), "-p", "P<0.5 [bold]"]) == 2
    assert "'P<0.5 [bold]'" in _one_line(capsys.readouterr().err)


def test_hint_with_brackets_survives(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        fail("stormpy is missing: pip install 'save-odd[storm]'")
    assert info.value.code == 2
    assert _one_line(capsys.readouterr().err) == (
        "error: stormpy is missing: pip install 'save-odd[storm]'"
    )


def test_check_output_keeps_names(odd_scg: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_app(["check", str(odd_scg), "-p", PROP]) == 1
    out = capsys.readouterr().out
    assert "x] [bold].json: 3 situations" in out  # the table's title
    for name in NAMES:
        assert name in out
    assert "1. s2 ([/x]b): 0.25" in out and "2. s1 ([bold]a): 0.07" in out
    assert f"p1: {PROP}  violated in 2 situation(s)" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["show"],
        ["show", "--top"],
        ["select", "--current", "s1", "-p", PROP],
        ["explain", "--situation", "s1", "-p", PROP],
    ],
)
def test_other_outputs_keep_names(
    odd_scg: Path, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    args = [argv[0], str(odd_scg), *argv[1:]]
    if args[-1] == "--top":
        args.append("3")
    assert run_app(args) in (0, 1)
    out = capsys.readouterr().out
    if argv[0] == "select":
        assert "x] [bold].json" in out and "no candidate satisfies every property" in out
    elif argv[0] == "explain":
        assert f"{PROP} from s1" in out
    else:
        assert all(name in out for name in NAMES)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", "examples/maritime/scenario.yaml", "--episodes", "0"], "'--episodes'"),
        (["learn"], "Missing argument 'odd_file'"),
        (["learn", "examples/maritime/odd.yaml", "t.csv"], "Missing option '-o'"),
        (["learn", "examples/maritime/odd.yaml", "t.csv", "-o"], "'-o' requires an argument"),
        (["check", "x.json", "--bogus"], "No such option: --bogus"),
        (["nosuch"], "No such command 'nosuch'"),
        (["check", "x.json", "--top", "many"], "'--top'"),
    ],
)
def test_usage_errors_are_one_line(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("error: ") and expected in line


def test_help_still_prints(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_app(["check", "--help"]) == 0
    assert "--property" in capsys.readouterr().out


def test_select_current_failure_is_bad_input(
    odd_scg: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(["select", str(odd_scg), "--current", "f1", "-p", PROP]) == 2
    assert _one_line(capsys.readouterr().err) == (
        "error: --current f1 is a failure state, not a situation"
    )


@pytest.mark.parametrize(
    "exc", [SaveOddError("bad [/x] input"), DependencyNotInstalled("pip install 'a[storm]'")]
)
def test_library_errors_print_literally(
    exc: SaveOddError, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import save_odd.scg as scg_package  # the show command imports load_any from here

    def boom(*_: object) -> None:
        raise exc

    monkeypatch.setattr(scg_package, "load_any", boom)
    assert run_app(["show", "x.json"]) == 2
    assert _one_line(capsys.readouterr().err) == f"error: {exc}"


def test_bug_is_exit_3_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import save_odd.scg as scg_package  # the show command imports load_any from here

    def boom(*_: object) -> None:
        raise ZeroDivisionError("oops [/x]")

    monkeypatch.setattr(scg_package, "load_any", boom)
    monkeypatch.delenv("SAVE_ODD_DEBUG", raising=False)
    assert run_app(["show", "x.json"]) == 3
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("internal error: ZeroDivisionError: oops [/x]")


def test_json_output_unchanged(odd_scg: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_app(["show", str(odd_scg), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["name"] for r in rows] == NAMES


ODD = "examples/maritime/odd.yaml"
SCENARIO = "examples/maritime/scenario.yaml"
DEPLOYMENT = "examples/maritime/deployment.yaml"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["learn", ODD, "t.csv", "-o", "o.json", "--alpha", "inf"], "--alpha must be a finite"),
        (["learn", ODD, "t.csv", "-o", "o.json", "--alpha", "nan"], "got nan"),
        (["learn", ODD, "t.csv", "-o", "o.json", "--prior-weight", "inf"], "--prior-weight must"),
        (["ais", "a.csv", "--odd", ODD, "-o", "o.csv", "--step", "inf"], "--step must be"),
        (["ais", "a.csv", "--odd", ODD, "-o", "o.csv", "--max-gap", "0"], "--max-gap must be"),
        (["ais", "a.csv", "--odd", ODD, "-o", "o.csv", "--range-nm", "-1"], "--range-nm must"),
        (["check", "x.json", "-p", PROP, "--confidence", "1"], "confidence must be in (0, 1)"),
        (["check", "x.json", "-p", PROP, "--top", "-1"], "--top must be"),
        (["select", "x.json", "--current", "s1", "-p", PROP, "--seed", "-1"], "--seed must be"),
        (["simulate", SCENARIO, "--seed", "-1"], "--seed must be a whole number in [0, "),
        (["simulate", SCENARIO, "--perturb", "crowd:1000000000@0"], "whole number 1 to 64"),
        (["simulate", SCENARIO, "--perturb", "speedup:1e999@0"], "got inf"),
        (["deploy", DEPLOYMENT, "--forgetting", "inf"], "--forgetting must be"),
        (["deploy", DEPLOYMENT, "--seed", "-3"], "--seed must be"),
        (
            ["deploy", DEPLOYMENT, "--steps", "100001"],
            "--steps must be a whole number in [1, 100000]",
        ),
        (["experiment", "rq1", "--variants", "0"], "--variants must be"),
        (["experiment", "rq3", "--repeats", "0"], "--repeats must be"),
        (["demo", "--episodes", "0"], "--episodes must be"),
        (["synthesise", "x.json", "-p", PROP, "--max-sinks", "-2"], "--max-sinks must be"),
    ],
)
def test_numeric_options_are_checked_first(
    tmp_path: Path,
    argv: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Bad numbers fail at once, as one line naming the option, before any file is read."""
    root = Path(__file__).resolve().parents[2]
    argv = [str(root / a) if a.startswith("examples/") else a for a in argv]
    monkeypatch.chdir(tmp_path)
    assert run_app(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("error: ") and message in line
    assert list(tmp_path.iterdir()) == []


def test_scenario_file_numbers_fail_in_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = Path(__file__).resolve().parents[2]
    text = (root / SCENARIO).read_text(encoding="utf-8")
    bad = tmp_path / "s.yaml"
    bad.write_text(text.replace("seed: 0", "seed: -1"), encoding="utf-8")
    assert run_app(["simulate", str(bad), "-o", str(tmp_path / "t.csv")]) == 2
    assert f"{bad}, line 6, seed: must be a whole number" in _one_line(capsys.readouterr().err)


def test_no_blank_line_from_progress_bars(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A progress bar on a non-terminal stderr is off: stderr is exactly the error line."""
    argv = ["learn", str(maritime_odd_path), str(tmp_path), "-o", str(tmp_path / "o.json")]
    assert run_app(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path}: cannot read trace") and err.count("\n") == 1


def test_explain_says_when_the_path_search_stopped_at_its_budget(
    small_scg: AugmentedSCG, capsys: pytest.CaptureFixture[str]
) -> None:
    from save_odd.analysis.explain import explain
    from save_odd.cli.analysis import print_explanation

    full = explain(small_scg, PROP, small_scg.situations[0], 3)
    cut = explain(small_scg, PROP, small_scg.situations[0], 3, max_expansions=1)
    assert full.paths_complete and not cut.paths_complete
    print_explanation(full, 3)
    assert "stopped at its budget" not in capsys.readouterr().out
    print_explanation(cut, 3)
    assert "path search stopped at its budget (1 prefixes extended)" in capsys.readouterr().out
