"""The procedure kinds rtahs knows, by name (``procedure:`` in procedures/*.yaml)."""

from __future__ import annotations

from rtahs.procedures.base import Procedure
from rtahs.procedures.bridge_flutter import BridgeFlutter
from rtahs.procedures.buffeting import Buffeting
from rtahs.procedures.delay_identification import DelayIdentification
from rtahs.procedures.flutter import Flutter
from rtahs.procedures.force_balance import ForceBalance
from rtahs.procedures.free_vibration import FreeVibration
from rtahs.procedures.rths_benchmark import RthsBenchmark
from rtahs.procedures.sensor_calibration import SensorCalibration
from rtahs.procedures.sine_sweep import SineSweep
from rtahs.procedures.viv import Viv
from rtahs.results.journal import ABORTED, FINISHED

PROCEDURES: dict[str, Procedure] = {p.name: p for p in (DelayIdentification(), SineSweep(), ForceBalance(), FreeVibration(), Viv(),
                                                         SensorCalibration(), Flutter(), RthsBenchmark(), Buffeting(),
                                                         BridgeFlutter())}


def get_procedure(kind: str) -> Procedure:
    """The procedure of that kind; KeyError names the known kinds."""
    try:
        return PROCEDURES[kind]
    except KeyError:
        raise KeyError(f"unknown procedure kind {kind!r}; known: {', '.join(sorted(PROCEDURES))}") from None


def ended_as_designed(kind: str, status: str) -> bool:
    """Whether a run of procedure ``kind`` that ended with ``status`` is a result: finished, or
    aborted by a safety trip where the procedure counts a trip as a measurement (``TRIP_IS_RESULT``)."""
    return status == FINISHED or (status == ABORTED and get_procedure(kind).TRIP_IS_RESULT)
