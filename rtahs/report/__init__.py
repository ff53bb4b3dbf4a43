"""Figures and documents built from stored results."""

from pathlib import Path


def build_report(results_dir: Path, jobs: int = 1) -> Path:
    """Rebuild a results folder's report, its figures drawn in ``jobs`` processes (see ``rtahs.report.document``)."""
    from rtahs.report.document import build_report as build  # late: the document needs the procedures, which need plots

    return build(results_dir, jobs)
