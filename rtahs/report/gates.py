"""Every acceptance gate of a results folder, evaluated on its stored summaries (``rtahs.acceptance``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml

from rtahs.acceptance import GateResult, evaluate
from rtahs.acceptance import GateSpec
from rtahs.procedures.steps import input_columns
from rtahs.results.layout import CAMPAIGN_YAML, RUNS_TABLE, SUMMARY_DIR
from rtahs.procedures.registry import get_procedure


def summary_path(results_dir: Path, step: str, table: str) -> Path:
    return results_dir / SUMMARY_DIR / (f"{step}_{table}.csv" if table else f"{step}.csv")


def folder_gates(results_dir: Path) -> list[GateResult]:
    """Every gate of a results folder's campaign, evaluated on its stored summaries."""
    campaign = yaml.safe_load((results_dir / CAMPAIGN_YAML).read_text(encoding="utf-8")) or {}
    steps = [step for step in campaign.get("steps", []) if step.get("acceptance")]
    if not steps:
        return []
    runs = pd.read_parquet(results_dir / RUNS_TABLE)
    results = []
    for step in steps:
        step_runs = runs[runs["step"] == step["name"]] if "step" in runs else runs.iloc[0:0]
        group_by = input_columns(step_runs, get_procedure(step["procedure"])) if not step_runs.empty else []
        for spec in step["acceptance"]:
            gate = GateSpec.model_validate(spec)
            path = summary_path(results_dir, step["name"], gate.table)
            if not path.is_file():
                results.append(GateResult(step["name"], gate, (), f"no summary/{path.name} (no finished run)"))
                continue
            results.append(evaluate(step["name"], gate, pd.read_csv(path), group_by))
    return results
