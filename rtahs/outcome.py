"""What a run produced: every tick's channels and how it ended (shared by rigs and loops)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtahs import channels as ch


@dataclass
class RunOutcome:
    """The record of one run: channels per tick (``channels.RECORD_CHANNELS``) and how it ended."""

    record: np.ndarray
    dt_s: float
    status: str  # finished | aborted (a safety rule tripped) | interrupted (operator stop)
    reason: str
    trip_rule: str
    timing: dict[str, float] = field(default_factory=dict)
    pacing: str = "compiled"  # compiled | stepped | realtime | conventional
    trip: dict[str, float] = field(default_factory=dict)  # time_s, value, limit of the trip (if any)
    tick_compute_us: np.ndarray | None = None  # per tick, when stepped from Python
    tick_late_us: np.ndarray | None = None  # per tick, when paced at the wall clock
    # every safety event in order (the first is the trip): rule, time_s, value, limit, description
    safety_events: list[dict[str, Any]] = field(default_factory=list)
    safety_events_dropped: int = 0  # events beyond the controller's log capacity (counted, not kept)

    def channel(self, name: str) -> np.ndarray:
        return self.record[:, ch.RECORD_INDEX[name]]
