"""File formats at the edges: YAML with line numbers, tables, model files."""

from __future__ import annotations

from save_odd.io.yaml_lines import LocatedYaml, load_located_yaml

__all__ = ["LocatedYaml", "load_located_yaml"]
