"""The paper's evaluation, seeded and saved: RQ1, RQ2 campaigns, sweeps, RQ3, the authors'."""

from __future__ import annotations

from save_odd.experiments.authors import (
    AuthorsComparison,
    lazy_turn_model,
    parse_authors_rq1,
    reproduce_authors,
)
from save_odd.experiments.campaign import CampaignSpec, replicate_seed, run_campaigns
from save_odd.experiments.executor import Executor, run_tasks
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
from save_odd.experiments.rq2 import run_rq2, summarise_replicates
from save_odd.experiments.rq3 import Rq3Row, authors_prism_rows, run_rq3
from save_odd.experiments.sweep import run_sweep

__all__ = [
    "AuthorsComparison",
    "CampaignSpec",
    "Executor",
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
    "replicate_seed",
    "reproduce_authors",
    "run_campaigns",
    "run_rq1",
    "run_rq2",
    "run_rq3",
    "run_sweep",
    "run_tasks",
    "summarise_replicates",
]
