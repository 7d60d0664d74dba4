"""The paper's evaluation, seeded and saved: RQ1, RQ2, RQ3 and the authors' artefacts."""

from __future__ import annotations

from save_odd.experiments.authors import (
    AuthorsComparison,
    lazy_turn_model,
    parse_authors_rq1,
    reproduce_authors,
)
from save_odd.experiments.paths import default_paper_dir
from save_odd.experiments.rq1 import (
    Rq1Row,
    Rq1Table,
    Variant,
    authors_properties,
    make_variant,
    random_counts_scg,
    run_rq1,
)
from save_odd.experiments.rq3 import Rq3Row, authors_prism_rows, run_rq3

__all__ = [
    "AuthorsComparison",
    "Rq1Row",
    "Rq1Table",
    "Rq3Row",
    "Variant",
    "authors_prism_rows",
    "authors_properties",
    "default_paper_dir",
    "lazy_turn_model",
    "make_variant",
    "parse_authors_rq1",
    "random_counts_scg",
    "reproduce_authors",
    "run_rq1",
    "run_rq3",
]
