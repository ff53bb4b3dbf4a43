"""The tracking metrics a replay can compute offline from the commands it sent (open loop)."""

from __future__ import annotations

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rtahs import channels as ch
from rtahs.analysis.nrms import nrms_pct
from rtahs.replay.run import ReplayResult


DOF_CHANNELS = {dof: (f"target_{dof}_{unit}", f"command_{dof}_{unit}", f"measured_{dof}_{unit}", unit)
                 for dof, unit in zip(ch.DOF_NAMES, ("m", "rad"))}


_MAX_DELAY_S = 0.1


def _nrms_or_none(target: np.ndarray, other: np.ndarray) -> float | None:
    try:
        return nrms_pct(target, other)
    except ValueError:  # a DOF that did not move (zero target) or a non-finite record
        return None


def _delayed(command: np.ndarray, dt_s: float, delay_s: float) -> np.ndarray:
    """The rig's pure-delay response to ``command``: command row i is the set point for t_{i+1}."""
    times = (np.arange(command.size) + 1) * dt_s
    return np.interp(np.arange(command.size) * dt_s - delay_s, times, command)


def identify_delay_s(command: np.ndarray, measured: np.ndarray, dt_s: float) -> float | None:
    """The pure delay tau (s) that best maps the command onto the measured displacement (least squares).

    Searched over [0, 100 ms] in tenths of a tick; None when the command does not move.
    """
    c = np.asarray(command, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    if c.size < 4 or not np.all(np.isfinite(c)) or not np.all(np.isfinite(m)) or np.ptp(c) == 0.0:
        return None
    skip = math.ceil(_MAX_DELAY_S / dt_s) + 1  # the first ticks have no delayed command yet
    if c.size <= 2 * skip:
        return None
    candidates = np.arange(0.0, _MAX_DELAY_S + 1e-12, dt_s / 10)
    errors = [float(np.sum((m[skip:] - _delayed(c, dt_s, tau)[skip:]) ** 2)) for tau in candidates]
    return float(candidates[int(np.argmin(errors))])


def offline_metrics(result: ReplayResult) -> dict[str, Any]:
    """Per DOF: how the replayed commands differ from the recorded, and the tracking each implies."""
    recording, dt = result.run.recording, result.run.recording.dt_s
    n = min(result.n_recorded, result.n_replayed)
    metrics: dict[str, Any] = {}
    for dof, (target_name, command_name, measured_name, unit) in DOF_CHANNELS.items():
        target_rec = recording[target_name][:n].astype(np.float64)
        target_rep = result.replayed[target_name][:n].astype(np.float64)
        command_rec = recording[command_name][:n].astype(np.float64)
        command_rep = result.replayed[command_name][:n].astype(np.float64)
        measured = recording[measured_name][:n].astype(np.float64)
        delay = identify_delay_s(command_rec, measured, dt)
        entry: dict[str, Any] = {
            "unit": unit,
            "command_nrms_pct": _nrms_or_none(command_rec, command_rep),
            "command_max_abs_difference": float(np.max(np.abs(command_rep - command_rec))) if n else 0.0,
            "target_max_abs_difference": float(np.max(np.abs(target_rep - target_rec))) if n else 0.0,
            "tracking_nrms_pct_recorded": _nrms_or_none(target_rec, measured),
            "rig_delay_ms": None if delay is None else round(1e3 * delay, 6),
            "rig_model_nrms_pct": None, "tracking_nrms_pct_predicted_recorded": None, "tracking_nrms_pct_predicted_replayed": None,
        }
        if delay is not None:
            entry["rig_model_nrms_pct"] = _nrms_or_none(measured, _delayed(command_rec, dt, delay))
            entry["tracking_nrms_pct_predicted_recorded"] = _nrms_or_none(target_rec, _delayed(command_rec, dt, delay))
            entry["tracking_nrms_pct_predicted_replayed"] = _nrms_or_none(target_rep, _delayed(command_rep, dt, delay))
        metrics[dof] = entry
    return metrics
