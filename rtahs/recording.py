"""A run's time series as analysis sees it: channels by name, with the run's plan metadata.

Produced from a finished run (``from_outcome``) or loaded back from Parquet by the store (which
reads a channel only when it is first used); the analysis and the report only ever see this, so
``rtahs report`` works from stored data alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtahs import channels as ch
from rtahs.outcome import RunOutcome

UNITS = {c.name: c.unit for c in ch.RECORD_CHANNELS} | {"time_s": "s"}


@dataclass
class Recording:
    dt_s: float
    channels: Mapping[str, np.ndarray]  # a dict, or the stored file's channels read when used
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
        """Ticks recorded; a stored recording's (``StoredChannels.n_rows``) without reading a channel."""
        rows = getattr(self.channels, "n_rows", None)
        return len(self.channels["time_s"]) if rows is None else rows

    @classmethod
    def from_outcome(cls, outcome: RunOutcome, metadata: dict[str, Any]) -> "Recording":
        """Channels as stored: float32 (the acquisition's resolution), time in float64."""
        n = outcome.record.shape[0]
        channels = {"time_s": np.arange(n) * outcome.dt_s}
        for k, c in enumerate(ch.RECORD_CHANNELS):
            channels[c.name] = outcome.record[:, k].astype(np.float32)
        return cls(outcome.dt_s, channels, dict(metadata), outcome.status, outcome.reason)
