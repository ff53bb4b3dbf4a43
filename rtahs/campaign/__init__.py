"""Campaigns: YAML files with line numbers -> validated runs -> results folder (DESIGN.md sections 2 and 4).

``loader`` reads YAML keeping lines, ``overrides`` applies ``--set``, ``schema`` validates the
document, ``definitions`` reads procedures/*.yaml, ``plan`` resolves and prepares every run,
``runner`` executes them into the folder ``store`` writes and ``tables`` summarizes.
"""
