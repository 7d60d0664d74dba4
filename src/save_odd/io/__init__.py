"""File formats at the edges: text decoding, bounded JSON and YAML with line numbers.

Names load with their module on first use, so the command line can check numbers
(:mod:`save_odd.io.numbers`) without loading YAML or pydantic.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from save_odd.lazy import lazy_exports

if TYPE_CHECKING:
    from save_odd.io.json_input import MAX_JSON_DEPTH, load_json, read_json_file
    from save_odd.io.text import decode_text, read_text
    from save_odd.io.yaml_lines import (
        MAX_YAML_ALIASES,
        MAX_YAML_DEPTH,
        MAX_YAML_NODES,
        LocatedYaml,
        load_located_yaml,
        read_located_yaml,
    )

__all__ = [
    "MAX_JSON_DEPTH",
    "MAX_YAML_ALIASES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "LocatedYaml",
    "decode_text",
    "load_json",
    "load_located_yaml",
    "read_json_file",
    "read_located_yaml",
    "read_text",
]

_LAZY = {
    name: f"save_odd.io.{module}"
    for module, names in (
        ("json_input", ("MAX_JSON_DEPTH", "load_json", "read_json_file")),
        ("text", ("decode_text", "read_text")),
        (
            "yaml_lines",
            (
                "MAX_YAML_ALIASES",
                "MAX_YAML_DEPTH",
                "MAX_YAML_NODES",
                "LocatedYaml",
                "load_located_yaml",
                "read_located_yaml",
            ),
        ),
    )
    for name in names
}
"""Public name -> the module that defines it."""

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals(), __all__)
del lazy_exports  # the loader is no name of this package
