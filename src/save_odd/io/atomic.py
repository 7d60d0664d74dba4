"""All-or-nothing outputs: write beside each target, rename them all once every one is ready."""

from __future__ import annotations

import errno
import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from save_odd.errors import OutputError, SaveOddError

__all__ = ["OutputSet", "atomic_outputs", "make_folder"]

_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS})


@dataclass
class _Staged:
    target: Path
    temp: Path
    folder: bool


@dataclass
class OutputSet:
    """The outputs of one command, staged beside their targets until :meth:`commit`.

    Get a staging path with :meth:`file` (or :meth:`folder`), write to it, and let
    :func:`atomic_outputs` commit: every staged file is renamed onto its target only after the
    whole block succeeded, so a failing command leaves every existing target as it was.
    A target that is not a regular file (``/dev/null``, ``/dev/full``, a pipe) cannot be
    replaced by a rename; it is written to directly.
    """

    staged: list[_Staged] = field(default_factory=list)
    direct: list[Path] = field(default_factory=list)

    def file(self, target: str | Path, *, parents: bool = False) -> Path:
        """Where to write the file meant for ``target``.

        Args:
            target: The output file the user asked for.
            parents: Create missing parent folders (otherwise a missing folder is an error).

        Returns:
            A fresh path in the target's folder whose name ends with the target's name (so
            writers that look at suffixes pick the same format), or ``target`` itself when it
            is a device or pipe.

        Raises:
            SaveOddError: The target is a folder, or its folder does not exist.
        """
        path = Path(target)
        real = path.resolve()
        if real.exists() and not real.is_file():
            if real.is_dir():
                raise OutputError(f"{path}: is a folder, expected a file name")
            self.direct.append(path)
            return path  # a device or pipe: no rename possible, write through
        self._parent(path, real, parents)
        temp = real.with_name(f".{secrets.token_hex(4)}.{real.name}")
        self.staged.append(_Staged(path, temp, folder=False))
        return temp

    def folder(self, target: str | Path) -> Path:
        """A fresh folder to fill in place of the folder ``target``.

        On commit, a new target becomes the staged folder; an existing one keeps the files
        it has and gets every staged file, each replaced by a rename.

        Raises:
            SaveOddError: The target exists and is not a folder.
        """
        path = Path(target)
        real = path.resolve()
        if real.exists() and not real.is_dir():
            raise OutputError(f"{path}: exists and is not a folder")
        self._parent(path, real, parents=True)
        temp = real.with_name(f".{secrets.token_hex(4)}.{real.name}")
        temp.mkdir()
        self.staged.append(_Staged(path, temp, folder=True))
        return temp

    @staticmethod
    def _parent(path: Path, real: Path, parents: bool) -> None:
        parent = real.parent
        if parent.is_dir():
            return
        if parent.exists():
            raise OutputError(f"{path}: {path.parent} is not a folder")
        if not parents:
            raise OutputError(f"{path}: folder {path.parent} does not exist")
        make_folder(parent, name=path)

    def name_targets(self, text: str) -> str:
        """``text`` with every staging path replaced by its target (for error messages)."""
        for s in self.staged:
            text = text.replace(str(s.temp), str(s.target))
        return text

    def written_by(self, exc: OSError) -> str | None:
        """The target(s) an ``OSError`` raised while writing is about, or None if it is not.

        An error naming a staging path or target is about that target; one naming no file
        with a write errno (full disk, quota, file too large, I/O, read-only) is about the
        targets written directly (devices), else about all of them.
        """
        if exc.filename is not None:
            name = str(exc.filename)
            paths = {str(s.temp): s.target for s in self.staged}
            paths |= {str(s.target): s.target for s in self.staged}
            paths |= {str(p): p for p in self.direct}
            hit = paths.get(name)
            return None if hit is None else str(hit)
        if exc.errno not in _WRITE_ERRNOS:
            return None
        targets = self.direct or [s.target for s in self.staged]
        return ", ".join(dict.fromkeys(map(str, targets))) if targets else None

    def commit(self) -> None:
        """Rename every staged output onto its target, in the order they were staged.

        Raises:
            SaveOddError: A staged output is missing (its writer did not write it) or a rename
                fails.
        """
        for s in self.staged:
            if not s.temp.exists():
                raise OutputError(f"{s.target}: nothing was written")
        for s in self.staged:
            try:
                if s.folder:
                    _merge_folder(s.temp, s.target.resolve())
                else:
                    s.temp.replace(s.target.resolve())
            except OSError as exc:
                raise OutputError(f"{s.target}: cannot write ({exc.strerror or exc})") from None
        self.staged.clear()

    def discard(self) -> None:
        """Remove every staged output; targets are untouched."""
        for s in self.staged:
            if s.folder:
                shutil.rmtree(s.temp, ignore_errors=True)
            elif s.temp.is_symlink() or s.temp.exists():
                s.temp.unlink(missing_ok=True)
        self.staged.clear()


def _merge_folder(source: Path, target: Path) -> None:
    """Move ``source``'s tree onto ``target`` (a rename when ``target`` does not exist)."""
    if not target.exists():
        source.replace(target)
        return
    for root, _dirs, files in os.walk(source):
        rel = Path(root).relative_to(source)
        dest = target / rel
        if dest.exists() and not dest.is_dir():
            raise OutputError(f"{dest}: exists and is not a folder")
        dest.mkdir(exist_ok=True)
        for name in files:
            src = Path(root) / name
            if (dest / name).is_dir():
                raise OutputError(f"{dest / name}: is a folder, expected a file")
            src.replace(dest / name)
    shutil.rmtree(source, ignore_errors=True)


@contextmanager
def atomic_outputs() -> Iterator[OutputSet]:
    """Collect a command's outputs and commit them together when the block succeeds.

    On any exception every staged output is removed and the targets keep their old content.
    A write error (``OSError``, e.g. a full disk) becomes a :class:`SaveOddError` naming the
    target, and any error message that names a staging path names its target instead.

    Example:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> with atomic_outputs() as out:
        ...     _ = out.file(folder / "a.txt").write_text("a")
        ...     _ = out.file(folder / "b.txt").write_text("b")
        >>> sorted(p.name for p in folder.iterdir())
        ['a.txt', 'b.txt']
    """
    outputs = OutputSet()
    try:
        yield outputs
        outputs.commit()
    except SaveOddError as exc:
        renamed = outputs.name_targets(str(exc))
        outputs.discard()
        if renamed == str(exc):
            raise
        try:
            clean = type(exc)(renamed)
        except TypeError:  # pragma: no cover - every SaveOddError takes one message
            clean = SaveOddError(renamed)
        raise clean from None
    except OSError as exc:
        where = outputs.written_by(exc)
        outputs.discard()
        if where is None:
            raise
        raise OutputError(f"{where}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        outputs.discard()
        raise


def make_folder(
    folder: str | Path, *, what: str = "folder", name: str | Path | None = None
) -> Path:
    """``folder`` and its parents, created if missing; one line naming it when that fails.

    Raises:
        OutputError: ``NAME: cannot create WHAT (reason)``, ``NAME`` the folder unless given.
    """
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        shown = out if name is None else name
        raise OutputError(f"{shown}: cannot create {what} ({exc.strerror or exc})") from None
    return out
