"""The replay rig: plays a recorded run's sensor streams back into the controller, tick by tick.

A hybrid run records, every tick, the measurement vector the controller read
(``channels.MEASUREMENT_CHANNELS``: encoder displacements, load-cell forces, accelerations and the
two range-check channels). The simulated rig rounds every reading to float32 before the controller
sees it and the recording stores float32, so the float64 of a stored value *is* the value the
controller saw: replayed through the same controller the recording gives the same commands, bit
for bit (``rtahs.replay``).

The replay is open loop. ``command()`` stores the set point and lets the tick pass; it moves
nothing. What the rig "measures" at the next tick is what it measured when the run was made,
whatever the replayed controller commands: a different compensator can be studied offline for the
commands it would send, not for the motion they would cause.

The hardware limits the controller's safety layer enforces (stroke, sensor ranges, specimen mass,
which channels carry noise) come from the run's stored rig configuration (``run.json`` ``rig``):
the same numbers the rig gave the controller when the run was made.
"""

from __future__ import annotations

import numpy as np

from rtahs import channels as ch
from rtahs.config import RigConfig
from rtahs.recording import Recording
from rtahs.rig.registry import rig_limits


class ReplayRig:
    """A rig whose readings are a recording's measurement channels, one row per tick.

    ``reset`` rewinds to tick 0; ``read`` returns the recorded measurement of the current tick
    (layout ``channels.MEAS_*``, float64 of the stored float32); ``command`` stores the set point
    (``commands``) and advances one tick. Reading past the end of the recording is an error: a
    replay can only be as long as the run it plays.
    """

    kind = "replay"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, recording: Recording, rig: RigConfig) -> None:
        missing = [c.name for c in ch.MEASUREMENT_CHANNELS if c.name not in recording.channels]
        if missing:
            raise ValueError(f"the recording has no measurement channel {', '.join(missing)}: it cannot be replayed")
        self.recording = recording
        self.config = rig
        self.dt_s = float(recording.dt_s)
        self.limits = rig_limits(rig, self.dt_s)
        self._measurements = np.ascontiguousarray(
            np.column_stack([np.asarray(recording[c.name]).astype(np.float64) for c in ch.MEASUREMENT_CHANNELS]))
        self._commands = np.full((self.n_ticks, ch.N_DOF), np.nan)
        self._tick = 0

    @property
    def n_ticks(self) -> int:
        """Ticks the recording holds: the longest run this rig can play."""
        return int(self._measurements.shape[0])

    @property
    def tick(self) -> int:
        return self._tick

    @property
    def commands(self) -> np.ndarray:
        """The set points received so far, one row per tick (heave m, pitch rad)."""
        return self._commands[: self._tick].copy()

    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        """Rewind to tick 0. ``seed`` is ignored (the noise is in the recording); ``initial_position``
        too (a replay moves nothing). More ticks than recorded is an error."""
        if n_ticks > self.n_ticks:
            raise ValueError(f"the plan has {n_ticks} ticks but the recording only {self.n_ticks}: a replay cannot outlast its recording")
        self._tick = 0
        self._commands[:] = np.nan

    def read(self) -> np.ndarray:
        if self._tick >= self.n_ticks:
            raise IndexError(f"read at tick {self._tick}: the recording ends after {self.n_ticks} ticks")
        return self._measurements[self._tick].copy()

    def command(self, command: np.ndarray) -> None:
        if self._tick >= self.n_ticks:
            raise IndexError(f"command at tick {self._tick}: the recording ends after {self.n_ticks} ticks")
        self._commands[self._tick] = command
        self._tick += 1
