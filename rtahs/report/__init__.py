"""Figures and documents built from stored results."""

from collections.abc import Mapping
from pathlib import Path


def build_report(results_dir: Path, jobs: int = 1, missing: Mapping[str, str] | None = None) -> Path:
    """Rebuild a results folder's report, its figures drawn in ``jobs`` processes, without the
    ``missing`` runs (run_id -> why; see ``rtahs.report.document``)."""
    from rtahs.report.document import build_report as build  # late: the document needs the procedures, which need plots

    return build(results_dir, jobs, missing)
