"""Figures and documents built from stored results (``document.build_report``); the procedures
draw their figures with ``rtahs.plots``."""
