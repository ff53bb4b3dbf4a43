"""A run's time series as analysis sees it: channels by name, with the run's plan metadata.

Produced from a finished run (``from_outcome``) or loaded back from Parquet by the store; the
analysis and the report only ever see this, so ``rtahs report`` works from stored data alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtahs import channels as ch
from rtahs.outcome import RunOutcome

UNITS = {c.name: c.unit for c in ch.RECORD_CHANNELS} | {"time_s": "s"}


@dataclass
class Recording:
    dt_s: float
    channels: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)
    status: str = "finished"
    reason: str = ""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]

    @property
    def time_s(self) -> np.ndarray:
        return self.channels["time_s"]

    @property
    def n_ticks(self) -> int:
        return len(self.channels["time_s"])

    @classmethod
    def from_outcome(cls, outcome: RunOutcome, metadata: dict[str, Any]) -> "Recording":
        """Channels as stored: float32 (the acquisition's resolution), time in float64."""
        n = outcome.record.shape[0]
        channels = {"time_s": np.arange(n) * outcome.dt_s}
        for k, c in enumerate(ch.RECORD_CHANNELS):
            channels[c.name] = outcome.record[:, k].astype(np.float32)
        return cls(outcome.dt_s, channels, dict(metadata), outcome.status, outcome.reason)
