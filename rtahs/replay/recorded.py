"""A stored run as a replay reads it (``load_run``): its run.json, validated, and its recording."""

from __future__ import annotations

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from rtahs.campaign.errors import describe, fields_at, format_value, loc_path
from rtahs.config import ControllerConfig, Model, RigConfig
from rtahs.procedures.base import Procedure
from rtahs.procedures.registry import PROCEDURES
from rtahs.recording import Recording
from rtahs.results.layout import RUN_JSON, STORE_METRICS, TIMESERIES
from rtahs.results.store import read_json, read_timeseries


class ReplayError(ValueError):
    """A run folder that cannot be replayed (or overrides that cannot apply): one line saying why."""


class ReplayMismatch(AssertionError):
    """The replayed controller channels differ from the recorded ones; the message says where."""


@dataclass(frozen=True)
class RecordedRun:
    """A run folder read back: its run.json, its recording and the inputs they describe."""

    directory: Path
    record: dict[str, Any]
    recording: Recording
    procedure: Procedure
    params: Model
    rig: RigConfig
    controller: ControllerConfig
    seed: int


def _validation_line(exc: ValidationError, model: type[BaseModel], section: str) -> str:
    error = exc.errors()[0]
    loc = loc_path(error["loc"])
    allowed = describe(error, fields_at(model, loc[:-1]) if error["type"] == "extra_forbidden" else None)
    value = "" if error["type"] in ("missing", "extra_forbidden") else f" = {format_value(error['input'])}"
    return f"{'.'.join((section, *loc))}{value}: {allowed}"


def validate_section(model: type[BaseModel], data: Any, section: str, where: str) -> Any:
    """``data`` as a ``model`` (run.json's ``section``, read at ``where``); ``ReplayError`` in one line."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ReplayError(f"{where}: {_validation_line(exc, model, section)}") from None


def load_run(run_dir: str | Path) -> RecordedRun:
    """The run stored in ``run_dir`` (a folder with run.json and timeseries.parquet)."""
    directory = Path(run_dir)
    if directory.name == RUN_JSON and directory.is_file():
        directory = directory.parent
    if not directory.is_dir():
        raise ReplayError(f"{directory}: no such run folder")
    run_json, timeseries = directory / RUN_JSON, directory / TIMESERIES
    if not run_json.is_file():
        raise ReplayError(f"{directory}: not a run folder (no {run_json.name})")
    try:
        record = read_json(run_json)
    except ValueError as exc:
        raise ReplayError(f"{run_json}: not valid JSON: {exc}") from None
    if not timeseries.is_file():
        kept = f": its step kept metrics only (store: {STORE_METRICS}); nothing to replay" if record.get("store") == STORE_METRICS else ""
        raise ReplayError(f"{directory}: not a run folder (no {timeseries.name}){kept}")
    missing = [key for key in ("procedure", "params", "rig", "controller", "seed") if key not in record]
    if missing:
        raise ReplayError(f"{run_json}: missing {', '.join(missing)}: not a run record written by the campaign runner")
    kind = record["procedure"]
    if kind not in PROCEDURES:
        raise ReplayError(f"{run_json}: procedure = {kind!r}: unknown; known: {', '.join(sorted(PROCEDURES))}")
    procedure = PROCEDURES[kind]
    params = validate_section(procedure.Params, record["params"], "params", str(run_json))
    rig = validate_section(RigConfig, record["rig"], "rig", str(run_json))
    controller = validate_section(ControllerConfig, record["controller"], "controller", str(run_json))
    try:
        recording = read_timeseries(timeseries)
    except Exception as exc:  # noqa: BLE001 -- a damaged file, whatever pyarrow raises: say so in one line
        raise ReplayError(f"{timeseries}: cannot be read: {type(exc).__name__}: {' '.join(str(exc).split())}") from None
    return RecordedRun(directory, record, recording, procedure, params, rig, controller, int(record["seed"]))
