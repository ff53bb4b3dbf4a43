"""Figures and documents built from stored results."""

from rtahs.report.document import build_report

__all__ = ["build_report"]
