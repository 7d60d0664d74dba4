"""Read a DTMC written by PRISM or Storm (UMB or DRN, told by content) as an augmented SCG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from save_odd.errors import ScgFormatError
from save_odd.scg.model import AugmentedSCG

__all__ = ["markov_format", "read_markov_file"]


def markov_format(path: str | Path) -> str:
    """``"umb"`` (a tar archive) or ``"drn"`` (text with DRN sections), by the file's content.

    Raises:
        ScgFormatError: The file is neither, or cannot be read.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(512)
    except OSError as exc:
        raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    if len(head) >= 262 and head[257:262] == b"ustar":
        return "umb"
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith((b"@type", b"//")) and (b"@type" in head or b"@" in text[:1]):
        return "drn"
    raise ScgFormatError(f"{p}: neither a UMB archive nor a DRN file (no tar header, no @type)")


def read_markov_file(path: str | Path, failures: Sequence[str] | None = None) -> AugmentedSCG:
    """Read a UMB or DRN DTMC as an SCG.

    The labels in ``failures`` (default: those inside a ``failure`` label) become failure
    states, every other state a situation.
    """
    if markov_format(path) == "umb":
        from save_odd.scg.umb import read_umb

        return read_umb(path, failures)
    from save_odd.scg.drn import read_drn

    return read_drn(path, failures)
