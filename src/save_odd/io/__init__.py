"""File formats at the edges: text decoding, bounded JSON and YAML with line numbers."""

from __future__ import annotations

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
