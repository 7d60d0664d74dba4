from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import OutputError, SaveOddError, ScenarioError
from save_odd.io.atomic import atomic_outputs


def _files(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_commit_replaces_every_target(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text("old a")
    with atomic_outputs() as out:
        a = out.file(tmp_path / "a.json")
        b = out.file(tmp_path / "b.csv.gz")
        assert a.parent == tmp_path and a.name.endswith(".a.json") and a != tmp_path / "a.json"
        assert b.name.endswith(".b.csv.gz")
        a.write_text("new a")
        b.write_text("new b")
        assert (tmp_path / "a.json").read_text() == "old a"  # not before the block ends
    assert _files(tmp_path) == {"a.json": "new a", "b.csv.gz": "new b"}


@pytest.mark.parametrize(
    "error", [RuntimeError("boom"), ScenarioError("bad"), OSError(28, "No space left on device")]
)
def test_a_failure_leaves_every_target_as_it_was(tmp_path: Path, error: Exception) -> None:
    (tmp_path / "a.json").write_text("old a")
    (tmp_path / "b.json").write_text("old b")
    with pytest.raises((type(error), SaveOddError)), atomic_outputs() as out:
        out.file(tmp_path / "a.json").write_text("new a")
        out.file(tmp_path / "b.json").write_text("half")
        raise error
    assert _files(tmp_path) == {"a.json": "old a", "b.json": "old b"}  # no staging file left


def test_a_missing_folder_fails_before_anything_is_written(tmp_path: Path) -> None:
    (tmp_path / "good.pm").write_text("old")
    with (
        pytest.raises(OutputError, match=r"p\.pctl: folder .*nodir does not exist"),
        atomic_outputs() as out,
    ):
        out.file(tmp_path / "good.pm").write_text("new")
        out.file(tmp_path / "nodir" / "p.pctl")
    assert _files(tmp_path) == {"good.pm": "old"}


def test_parents_are_made_on_request(tmp_path: Path) -> None:
    with atomic_outputs() as out:
        out.file(tmp_path / "x" / "y" / "t.csv", parents=True).write_text("t")
    assert _files(tmp_path) == {"x/y/t.csv": "t"}


@pytest.mark.parametrize("kind", ["folder", "file-as-folder"])
def test_bad_targets_are_named(tmp_path: Path, kind: str) -> None:
    (tmp_path / "dir").mkdir()
    (tmp_path / "plain").write_text("x")
    target = tmp_path / "dir" if kind == "folder" else tmp_path / "plain" / "x.png"
    with (
        pytest.raises(OutputError, match=r"is a folder|is not a folder"),
        atomic_outputs() as out,
    ):
        out.file(target, parents=True)


def test_messages_name_the_target_not_the_staging_file(tmp_path: Path) -> None:
    target = tmp_path / "t.parquet"
    with pytest.raises(ScenarioError) as info, atomic_outputs() as out:
        staged = out.file(target)
        raise ScenarioError(f"{staged}: cannot write traces (disk full)")
    assert str(info.value) == f"{target}: cannot write traces (disk full)"


def test_oserror_on_a_staging_file_names_the_target(tmp_path: Path) -> None:
    target = tmp_path / "t.json"
    with pytest.raises(SaveOddError) as info, atomic_outputs() as out:
        staged = out.file(target)
        raise OSError(28, "No space left on device", str(staged))
    assert str(info.value) == f"{target}: cannot write (No space left on device)"


def test_oserror_about_another_file_passes_through(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError), atomic_outputs() as out:
        out.file(tmp_path / "t.json")
        (tmp_path / "missing-input.csv").read_text()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_devices_are_written_through() -> None:
    with (
        pytest.raises(OutputError, match=r"^/dev/full: cannot write \(No space left"),
        atomic_outputs() as out,
    ):
        assert out.file("/dev/full") == Path("/dev/full")
        Path(out.file("/dev/full")).write_text("x" * 10)
    with atomic_outputs() as out:
        out.file(os.devnull).write_text("fine")
    assert Path(os.devnull).exists() and not Path(os.devnull).is_file()


def test_a_symlink_target_replaces_the_file_it_points_to(tmp_path: Path) -> None:
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    with atomic_outputs() as out:
        out.file(link).write_text("new")
    assert link.is_symlink() and real.read_text() == "new"


def test_folders_commit_new_and_merge_existing(tmp_path: Path) -> None:
    with atomic_outputs() as out:
        staged = out.folder(tmp_path / "run")
        (staged / "sub").mkdir()
        (staged / "sub" / "a.json").write_text("a")
    assert _files(tmp_path) == {"run/sub/a.json": "a"}
    (tmp_path / "run" / "keep.txt").write_text("k")
    with atomic_outputs() as out:
        staged = out.folder(tmp_path / "run")
        (staged / "sub").mkdir()
        (staged / "sub" / "a.json").write_text("a2")
    assert _files(tmp_path) == {"run/keep.txt": "k", "run/sub/a.json": "a2"}
    with pytest.raises(RuntimeError), atomic_outputs() as out:
        (out.folder(tmp_path / "run") / "keep.txt").write_text("lost")
        raise RuntimeError
    assert _files(tmp_path) == {"run/keep.txt": "k", "run/sub/a.json": "a2"}


def test_an_output_never_written_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text("old")
    with (
        pytest.raises(OutputError, match=r"b\.json: nothing was written"),
        atomic_outputs() as out,
    ):
        out.file(tmp_path / "a.json").write_text("new")
        out.file(tmp_path / "b.json")
    assert _files(tmp_path) == {"a.json": "old"}


@settings(deadline=None, max_examples=40)
@given(
    names=st.lists(
        st.sampled_from(["a.json", "b.csv", "c.csv.gz", "d.png", "e.pm", "f"]),
        min_size=1,
        max_size=5,
        unique=True,
    ),
    existing=st.sets(st.integers(0, 4)),
    fail_at=st.one_of(st.none(), st.integers(0, 5)),
)
def test_all_or_nothing(
    tmp_path_factory: pytest.TempPathFactory,
    names: list[str],
    existing: set[int],
    fail_at: int | None,
) -> None:
    """Whatever fails, and wherever: the targets hold either all old or all new content."""
    folder = tmp_path_factory.mktemp("outs")
    old = {n: f"old {n}" for i, n in enumerate(names) if i in existing}
    for n, text in old.items():
        (folder / n).write_text(text)
    failed = fail_at is not None and fail_at <= len(names)
    try:
        with atomic_outputs() as out:
            for i, n in enumerate(names):
                if i == fail_at:
                    raise RuntimeError("stop")
                out.file(folder / n).write_text(f"new {n}")
            if fail_at == len(names):
                raise RuntimeError("stop after writing")
    except RuntimeError:
        assert failed
    expected = old if failed else {n: f"new {n}" for n in names}
    assert _files(folder) == expected
