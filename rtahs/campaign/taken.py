"""Results passed between steps: a value written ``{from: <step>.<metric>}``.

In a step's ``params``, ``rig`` or ``controller`` block, any value may instead be a mapping with
the one key ``from`` naming an earlier step and one of the metrics its procedure produces
(``Procedure.METRICS``)::

    - name: cases
      procedure: free_vibration
      controller:
        compensation: {alpha: {from: delay_id.delay_ms}}   # any field, at any depth

An optional ``scale`` multiplies the value, for a result in other units than the field's: the
compensator's initial delay ``alpha`` is in ticks, the delay identification's ``delay_ms`` in
milliseconds, so at 2 ms a tick ``alpha: {from: identification.delay_ms, scale: 0.5}``.

The earlier step must have exactly one run (no grid, no replicates): its metric is then one
number, without a rule to pick among runs. The value is the metric of that run as stored in its
``run.json`` once it has finished and would be kept by a resumed session (intact, same code);
until then the step is *waiting* (``campaign.plan.plan_campaign``). The value becomes part of
the run's inputs like any other, so a changed result gives the dependent runs new ids: they run
again, and the old ones are stale.

This module finds those entries in a step (``takes``), removes them from its blocks
(``without_takes``) and checks them against the campaign (``check_takes``); ``campaign.plan``
resolves them.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rtahs.campaign.errors import NO_VALUE
from rtahs.campaign.loader import Document, join
from rtahs.campaign.schema import SECTIONS, CampaignSpec, StepSpec

FROM = "from"
SCALE = "scale"
SOURCE = re.compile(r"^([a-z0-9_]+)\.([a-z0-9_]+)$")  # <step>.<metric>
SOURCE_FORM = "{from: <step>.<metric>}"
MAX_SCALE = 1e9  # a scale is a unit conversion: finite, non-zero, at most this (or its inverse) in magnitude


@dataclass(frozen=True)
class Taken:
    """One value a step takes from an earlier step's result.

    ``section`` is params, rig or controller and ``path`` the field in it; ``step`` and
    ``metric`` name the result; ``where`` is the document path of the ``from:`` entry; ``scale``
    multiplies the metric.
    """

    section: str
    path: tuple[str, ...]
    step: str
    metric: str
    where: str
    scale: float = 1.0

    @property
    def key(self) -> str:
        """The dotted input it sets: ``controller.compensation.alpha``."""
        return join(self.section, *self.path)

    @property
    def source(self) -> str:
        """``<step>.<metric>`` as written (and ``x scale`` where scaled)."""
        return f"{self.step}.{self.metric}" + (f" x {self.scale:g}" if self.scale != 1.0 else "")

    def value(self, metric: float) -> float:
        """The field's value from the metric: the metric times ``scale``."""
        return metric * self.scale if self.scale != 1.0 else metric


def _scale_of(value: Mapping[str, Any]) -> float | None:
    """The entry's ``scale`` (1 if none), or None if it is not a finite non-zero number within
    ``MAX_SCALE`` of 1 (a bool is not a number here)."""
    scale = value.get(SCALE, 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale == 0:
        return None
    return float(scale) if 1 / MAX_SCALE <= abs(scale) <= MAX_SCALE else None


def is_taken(value: Any) -> bool:
    """Whether ``value`` is a ``{from: ...}`` entry (a mapping with the key ``from``)."""
    return isinstance(value, Mapping) and FROM in value


def _entries(block: Mapping[str, Any], parts: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    """(path, value) of every ``{from: ...}`` entry in the nested mapping ``block``."""
    found = []
    for key, value in block.items():
        path = parts + (str(key),)
        if is_taken(value):
            found.append((path, value))
        elif isinstance(value, Mapping):
            found += _entries(value, path)
    return found


def takes(step: StepSpec, here: str) -> list[Taken]:
    """The values ``step`` (at document path ``here``, ``steps.1``) takes from earlier steps.

    Only their form is read here (``check_takes`` checks it); a malformed entry is skipped.
    """
    taken = []
    for section in SECTIONS:
        for path, value in _entries(getattr(step, section)):
            match = SOURCE.fullmatch(value[FROM]) if isinstance(value[FROM], str) else None
            scale = _scale_of(value)
            if match is not None and scale is not None and set(value) <= {FROM, SCALE}:
                taken.append(Taken(section, path, match[1], match[2], join(here, section, *path, FROM), scale))
    return taken


def without_takes(block: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``block`` without its ``{from: ...}`` entries (a mapping left empty stays, empty)."""
    return {key: without_takes(value) if isinstance(value, Mapping) else copy.deepcopy(value)
            for key, value in block.items() if not is_taken(value)}


def check_takes(document: Document, spec: CampaignSpec, metrics_of: Mapping[str, tuple[str, tuple[str, ...]]]) -> None:
    """Every ``{from: ...}`` of the campaign is well formed and names an earlier step of one run
    and a metric its procedure produces; ``metrics_of`` maps each step's name to its procedure's
    kind and ``METRICS``. The first problem is a ``CampaignError`` at its line."""
    for section in ("rig", "controller"):
        for path, _ in _entries(getattr(spec, section)):
            raise document.error(join(section, *path), NO_VALUE, f"a value {SOURCE_FORM} belongs in a step's params, rig or "
                                                                 "controller block, after the step it names")
    index = {step.name: i for i, step in enumerate(spec.steps)}
    for i, step in enumerate(spec.steps):
        for section in SECTIONS:
            for path, value in _entries(getattr(step, section)):
                _check_take(document, spec, index, metrics_of, i, join(f"steps.{i}", section, *path), value)


def _check_take(document: Document, spec: CampaignSpec, index: Mapping[str, int], metrics_of: Mapping[str, tuple[str, tuple[str, ...]]],
                i: int, where: str, value: Mapping[str, Any]) -> None:
    extra = sorted(str(key) for key in value if key not in (FROM, SCALE))
    if extra:
        raise document.error(join(where, extra[0]), NO_VALUE, f"a value taken from an earlier step is {SOURCE_FORM}, "
                                                              f"with an optional {SCALE}: nothing else")
    if _scale_of(value) is None:
        raise document.error(join(where, SCALE), value[SCALE], f"must be a finite number, not zero, of magnitude within "
                                                               f"[{1 / MAX_SCALE:g}, {MAX_SCALE:g}]")
    source = value[FROM]
    match = SOURCE.fullmatch(source) if isinstance(source, str) else None
    at = join(where, FROM)
    if match is None:
        raise document.error(at, source, f"must be <step>.<metric> ({SOURCE_FORM}, e.g. calibration.skew_ms)")
    name, metric = match[1], match[2]
    if name not in index:
        raise document.error(at, source, f"no step named {name!r}; steps: {', '.join(index)}")
    if index[name] >= i:
        which = "this step" if index[name] == i else f"step {index[name]}, after this one"
        raise document.error(at, source, f"{name!r} is {which}: a step takes results only from a step before it")
    kind, metrics = metrics_of[name]
    if metric not in metrics:
        offered = f"one of {', '.join(metrics)}" if metrics else "none: it gives no metric to later steps"
        raise document.error(at, source, f"procedure kind {kind!r} (step {name!r}) has no metric {metric!r}; allowed: {offered}")
    source_step = spec.steps[index[name]]
    runs = math.prod(source_step.grid.sizes()) * source_step.replicates
    if runs != 1:
        raise document.error(at, source, f"step {name!r} has {runs} runs; a value is taken from a step of one run "
                                         "(no grid, no replicates)")
