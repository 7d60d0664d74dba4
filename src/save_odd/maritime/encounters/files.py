"""Encounter files: the format told by content, and folders expanded to the files they hold."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from save_odd.errors import ScenarioError
from save_odd.io.json_input import load_json
from save_odd.io.text import read_text
from save_odd.io.yaml_lines import load_located_yaml
from save_odd.maritime.encounters.case import EncounterCase
from save_odd.maritime.encounters.colav import is_colav, read_colav
from save_odd.maritime.encounters.dnv import is_dnv, read_dnv

__all__ = ["MAX_CASE_FILES", "MAX_FILE_BYTES", "encounter_files", "read_encounter"]

MAX_FILE_BYTES = 4_000_000
"""Largest encounter file read (the shipped ones are a few kilobytes)."""
MAX_CASE_FILES = 1000
"""Most encounter files one trial takes."""
_SUFFIXES = (".yaml", ".yml", ".json")


def _parse(path: Path) -> tuple[object, EncounterCase | None]:
    """(parsed data, the case) of a file; the case is None when it is in neither format."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read encounter file ({exc.strerror})") from None
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: {size:,} bytes, more than the limit of {MAX_FILE_BYTES:,}")
    text = read_text(path, what="encounter file", error=ScenarioError, utf16_32=True)
    stem = path.stem
    if text.lstrip().startswith(("{", "[")):
        data = load_json(text, source=str(path), error=ScenarioError)
        if is_dnv(data):
            return data, read_dnv(data, source=str(path), default_name=stem)
        return data, None
    located = load_located_yaml(text, source=str(path), error=ScenarioError)
    if is_colav(located.data):
        return located.data, read_colav(located, default_name=stem)
    if is_dnv(located.data):  # JSON is YAML; a DNV situation written in YAML reads too
        return located.data, read_dnv(located.data, source=str(path), default_name=stem)
    return located.data, None


def read_encounter(path: str | Path) -> EncounterCase:
    """Read one encounter file: colav-simulator YAML or a DNV traffic situation (by content).

    Raises:
        ScenarioError: The file cannot be read, is in neither format, or a field is wrong
            (one line naming the file and field).
    """
    p = Path(path)
    _, case = _parse(p)
    if case is None:
        raise ScenarioError(
            f"{p}: not an encounter file (neither a colav-simulator scenario with ship_list "
            "nor a DNV traffic situation with ownShip)"
        )
    return case


def encounter_files(paths: Iterable[str | Path]) -> list[EncounterCase]:
    """The cases of the files given; a folder gives every encounter file in it (sorted).

    In a folder, ``.yaml``/``.yml``/``.json`` files in neither format are skipped; a file
    named directly must be in one of them.

    Raises:
        ScenarioError: A path does not exist, a file is wrong, or a folder holds none.
    """
    cases: list[EncounterCase] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = [
                c
                for f in sorted(p.iterdir())
                if f.is_file() and f.suffix.lower() in _SUFFIXES
                for c in [_parse(f)[1]]
                if c is not None
            ]
            if not found:
                raise ScenarioError(f"{p}: folder holds no encounter file")
            cases.extend(found)
        elif p.exists():
            cases.append(read_encounter(p))
        else:
            raise ScenarioError(f"{p}: no such file or folder")
        if len(cases) > MAX_CASE_FILES:
            raise ScenarioError(f"more than {MAX_CASE_FILES} encounter files")
    return cases
