"""From a campaign file to the list of runs, every one validated and prepared before anything runs.

Resolution of each run's inputs (later wins)::

    rig:        RigConfig defaults <- campaign.rig <- step.rig <- grid rig.*, then procedure.rig_for_run
    controller: ControllerConfig defaults <- campaign.controller <- step.controller <- grid controller.*,
                then procedure.controller_for_run
    params:     Params defaults <- procedures/<name>.yaml params <- step.params <- grid params.* <- replicate

A value of a step's block written ``{from: <step>.<metric>}`` (``campaign.taken``) is the metric
of that earlier step's one run, once it is stored (``plan_campaign``'s ``results``); until then
that step and every step after it wait: their runs are validated and prepared with the field at
its default, but not run (``Planned.waiting``).

Each resolved model is validated and ``procedure.prepare`` is called once per run, so that every
mistake, down to a physics limit the procedure checks (``PlanError``), is a ``CampaignError`` at
the line that supplied the value before any folder exists. ``run_id`` hashes a run's resolved
inputs, so a resumed campaign recognises finished runs.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_args

from pydantic import BaseModel, ValidationError
from pydantic_core import to_jsonable_python

from rtahs.campaign.definitions import ProcedureDefinition, available, find_procedures_dir, load_definition
from rtahs.campaign.errors import NO_VALUE, CampaignError, format_value, from_validation
from rtahs.campaign.layers import Layered
from rtahs.campaign.loader import Document, compose, find_campaign, join, load_document
from rtahs.campaign.overrides import apply_overrides
from rtahs.campaign.schema import (RANDOM_COUNT, RANDOM_SEED, REPLICATE, SECTIONS, CampaignSpec, GridValue, StepSpec, canonical_key,
                                   validate_campaign, value_at, varied)
from rtahs.campaign.taken import Taken, check_takes, takes, without_takes
from rtahs.config import ConfigError, ControllerConfig, Model, RigConfig
from rtahs.results.identity import run_id_of, sha256_of
from rtahs.results.layout import STORE_TIMESERIES
from rtahs.rig.registry import check_rig_config



@dataclass(frozen=True)
class Campaign:
    """A validated campaign: its spec, its document (for error lines) and its procedure definitions."""

    spec: CampaignSpec
    document: Document
    definitions: dict[str, ProcedureDefinition]  # by procedure file name (step.procedure)
    file: Path


@dataclass(frozen=True)
class Run:
    """One run's resolved inputs. ``grid`` holds the values its step varies (canonical keys);
    ``store`` what its step keeps of it (``timeseries`` or ``metrics``: not an input, not in the run id)."""

    run_id: str
    step: str
    index: int
    procedure: str  # the procedure kind (registry key)
    params: Model
    rig: RigConfig
    controller: ControllerConfig
    seed: int
    grid: dict[str, Any]
    taken: dict[str, tuple[str, Any]] = field(default_factory=dict)  # key -> (step.metric, value) taken from an earlier step
    store: str = STORE_TIMESERIES


def run_name(run: Run) -> str:
    """A run as the listings and the failure lines name it: ``step [index] run_id``."""
    return f"{run.step} [{run.index}] {run.run_id}"


def varied_text(run: Run, separator: str = ", ") -> str:
    """What ``run``'s step varies for it, as ``mass_kg=20.0, rig.load_cell.noise_n=0.01`` (``params.`` left out),
    then what it takes from earlier steps, as ``controller.compensation.alpha=9.0 (from delay_id.delay_ms)``."""
    return separator.join([f"{key.removeprefix('params.')}={format_value(value)}" for key, value in run.grid.items()] +
                          [f"{key.removeprefix('params.')}={format_value(value)} (from {source})" for key, (source, value) in run.taken.items()])


@dataclass(frozen=True)
class Result:
    """What the plan may know of a step's one run: its stored ``metrics``, or None and ``why`` not."""

    metrics: Mapping[str, Any] | None
    why: str = ""


def nothing_stored(run: Run) -> Result:
    """The ``results`` of a campaign planned without a results folder (``rtahs validate``, ``--fresh``)."""
    return Result(None, "not run yet")


@dataclass(frozen=True)
class Planned:
    """A campaign's runs: those ready to run, in order, and those that wait for a result.

    ``waiting`` are the runs of the first step that takes a value no stored result gives yet,
    and of every step after it, validated and prepared with the taken values at their fields'
    defaults: their ids are not final. ``why`` says, per waiting step that takes a value, what it
    waits for (``controller.compensation.alpha from delay_id.delay_ms: waits for delay_id [0] 3f2a... (not run yet)``).
    """

    runs: list[Run]
    waiting: list[Run] = field(default_factory=list)
    why: dict[str, list[str]] = field(default_factory=dict)


def load_campaign(path: str | Path, *, sets: Sequence[str] = (), procedures_dir: Path | None = None) -> Campaign:
    """Find, read, override (``--set``) and validate a campaign and load the procedures it uses."""
    file = find_campaign(path)
    document = apply_overrides(compose(load_document(file), file.parent), sets)
    spec = validate_campaign(document)
    directory = find_procedures_dir(file, procedures_dir)
    names = available(directory)
    definitions: dict[str, ProcedureDefinition] = {}
    for i, step in enumerate(spec.steps):
        if step.procedure not in names:
            raise document.error(f"steps.{i}.procedure", step.procedure,
                                 f"no {directory / step.procedure}.yaml; allowed: {', '.join(names) or 'none'}")
        if step.procedure not in definitions:
            definitions[step.procedure] = load_definition(directory, step.procedure)
    _check_references(document, spec, definitions)
    metrics = {step.name: (definitions[step.procedure].spec.procedure, definitions[step.procedure].procedure.METRICS) for step in spec.steps}
    check_takes(document, spec, metrics)
    return Campaign(spec, document, definitions, file)


def _check_references(document: Document, spec: CampaignSpec, definitions: dict[str, ProcedureDefinition]) -> None:
    """Each ``reference:`` entry names a step and holds what that step's procedure compares
    (its ``Reference`` model): a misspelt key would otherwise leave a table without the thesis."""
    steps = {step.name: step for step in spec.steps}
    for name, values in spec.reference.items():
        where = join("reference", name)
        step = steps.get(name)
        if step is None:
            raise document.error(where, NO_VALUE, f"no step named {name!r}; steps: {', '.join(steps)}")
        procedure = definitions[step.procedure].procedure
        if not procedure.Reference.model_fields:
            raise document.error(where, NO_VALUE, f"procedure kind {procedure.name!r} compares nothing with a reference; leave it out")
        try:
            procedure.Reference.model_validate(values)
        except ValidationError as exc:
            raise from_validation(exc, procedure.Reference, lambda loc: document.locate(join(where, *loc))) from None


def plan_runs(campaign: Campaign) -> list[Run]:
    """Every run of the campaign that is ready to run without a stored result, in order (all of
    them in a campaign whose steps take no value from earlier ones)."""
    return plan_campaign(campaign).runs


def plan_campaign(campaign: Campaign, results: Callable[[Run], Result] = nothing_stored) -> Planned:
    """Every run of the campaign in order (steps, grid points, replicates), validated and prepared.

    ``results`` gives the stored result of an earlier step's run that a later step takes a value
    from; from the first step that takes one it does not give, the runs wait (``Planned``).
    """
    ready: list[Run] = []
    waiting: list[Run] = []
    why: dict[str, list[str]] = {}
    by_step: dict[str, list[Run]] = {}
    first_with: dict[str, Run] = {}
    shared: dict[tuple[str, str], Any] = {}  # the runs' equal rig and controller configs, one (frozen) object each
    for i, step in enumerate(campaign.spec.steps):
        definition = campaign.definitions[step.procedure]
        if step.replicates > 1 and REPLICATE not in definition.procedure.Params.model_fields:
            raise campaign.document.error(f"steps.{i}.replicates", step.replicates,
                                          f"procedure kind {definition.spec.procedure!r} has no 'replicate' parameter; must be 1")
        taken = takes(step, f"steps.{i}")
        values: dict[str, Any] = {}
        for take in taken:
            result = results(by_step[take.step][0]) if not waiting else Result(None)
            if result.metrics is None:
                if not waiting:  # the first step that waits: say for what (the later ones wait for it)
                    source = by_step[take.step][0]
                    why.setdefault(step.name, []).append(f"{take.key} from {take.source}: waits for {source.step} [0] {source.run_id} "
                                                         f"({result.why})")
            else:
                values[take.key] = _metric(campaign.document, take, result.metrics)
        pending = bool(waiting) or len(values) < len(taken)
        replicates = range(step.replicates) if step.replicates > 1 else [None]
        runs = by_step.setdefault(step.name, [])
        for index, (point, replicate) in enumerate(itertools.product(step.grid.points(campaign.spec.seed), replicates)):
            run = _resolve(campaign, i, index, definition, point, replicate, taken, None if pending else values, shared)
            runs.append(run)
            if pending:
                waiting.append(run)
                continue
            if run.run_id in first_with:
                twin = first_with[run.run_id]
                raise campaign.document.error(f"steps.{i}", step.name,
                                              f"run {index} has the same inputs as run {twin.index} of step {twin.step!r}")
            first_with[run.run_id] = run
            ready.append(run)
    return Planned(ready, waiting, why)


def waiting_lines(planned: Planned) -> list[str]:
    """What waits, one line per waiting step: ``waiting  cases [108 runs]  controller.x from calibration.skew_ms (...)``."""
    counts: dict[str, int] = {}
    for run in planned.waiting:
        counts[run.step] = counts.get(run.step, 0) + 1
    first = next(iter(planned.why), "")
    return [f"waiting  {step} [{n} run{'s' if n != 1 else ''}]  " +
            ("; ".join(planned.why[step]) if step in planned.why else f"after step {first!r}") for step, n in counts.items()]


def _metric(document: Document, take: Taken, metrics: Mapping[str, Any]) -> Any:
    """The value ``take`` takes from a stored run's ``metrics``: the metric it names, times its scale."""
    if take.metric not in metrics:
        raise document.error(take.where, take.source, f"the stored run of step {take.step!r} has no metric {take.metric!r}")
    metric = metrics[take.metric]
    if take.scale != 1.0 and (isinstance(metric, bool) or not isinstance(metric, (int, float))):
        raise document.error(take.where, take.source, f"the metric {take.metric!r} of step {take.step!r} is {metric!r}, not a number to scale")
    return take.value(metric)


def _resolve(campaign: Campaign, i: int, index: int, definition: ProcedureDefinition,
             point: tuple[GridValue, ...], replicate: int | None, taken: list[Taken], values: Mapping[str, Any] | None,
             shared: dict[tuple[str, str], Any]) -> Run:
    """One run's inputs; ``values`` are the ones it takes from earlier steps (by key), None while
    it waits: then each taken field keeps its default (it is checked to be a field). A rig or
    controller config equal to one in ``shared`` is that object (configs are frozen): a plan of
    10,000 runs holds one copy of each distinct config, not 10,000 (~13 kB a run)."""
    document, step = campaign.document, campaign.spec.steps[i]
    here = f"steps.{i}"
    layers = {section: Layered((document, join(here, section))) for section in SECTIONS}
    layers["rig"].overlay(campaign.spec.rig, document, "rig")
    layers["rig"].overlay(without_takes(step.rig), document, join(here, "rig"))
    layers["controller"].overlay(campaign.spec.controller, document, "controller")
    layers["controller"].overlay(without_takes(step.controller), document, join(here, "controller"))
    layers["params"].overlay(definition.spec.params, definition.document, "params")
    layers["params"].overlay(without_takes(step.params), document, join(here, "params"))
    procedure = definition.procedure
    models = {"params": procedure.Params, "rig": RigConfig, "controller": ControllerConfig}
    for take in taken:
        if not _is_field(models[take.section], take.path):
            raise document.error(take.where.removesuffix(".from"), NO_VALUE, f"no such field of {take.section} to take {take.source} into")
        if values is not None:
            layers[take.section].put(take.path, values[take.key], document, take.where)
    grid = {}
    for value in point:
        layers[value.section].put(value.path, value.value, document, join(here, value.source))
        grid[value.key] = value.value
    if replicate is not None:
        layers["params"].put((REPLICATE,), replicate, document, join(here, "replicates"))
        grid[join("params", REPLICATE)] = replicate
    params = layers["params"].validate(procedure.Params)
    rig = layers["rig"].validate(RigConfig)
    controller = layers["controller"].validate(ControllerConfig)
    try:
        rig = layers["rig"].validate(RigConfig, procedure.rig_for_run(params, rig).model_dump())
        controller = layers["controller"].validate(ControllerConfig, procedure.controller_for_run(params, controller).model_dump())
        check_rig_config(rig, controller.dt_s, procedure.prepare(params, rig, controller))
    except ConfigError as exc:
        raise _located(exc, layers) from None
    params_json = params.model_dump(mode="json")
    seed = int.from_bytes(sha256_of([campaign.spec.seed, step.name, params_json]), "big") % 2**32
    inputs = {"procedure": definition.spec.procedure, "params": params_json, "rig": rig.model_dump(mode="json"),
              "controller": controller.model_dump(mode="json"), "seed": seed}
    run_id = run_id_of(inputs)
    rig = shared.setdefault(("rig", json.dumps(inputs["rig"])), rig)
    controller = shared.setdefault(("controller", json.dumps(inputs["controller"])), controller)
    return Run(run_id, step.name, index, definition.spec.procedure, params, rig, controller, seed, grid,
               {take.key: (take.source, values[take.key]) for take in taken} if values is not None else {}, step.store)


def _is_field(model: type[BaseModel], path: tuple[str, ...]) -> bool:
    """Whether ``path`` names a field of ``model`` (through its nested models, an optional one too)."""
    for n, name in enumerate(path):
        info = model.model_fields.get(name)
        if info is None:
            return False
        if n + 1 < len(path):
            nested = [t for t in (info.annotation, *get_args(info.annotation)) if isinstance(t, type) and issubclass(t, BaseModel)]
            if not nested:
                return False
            model = nested[0]
    return True


def _located(exc: ConfigError, layers: dict[str, Layered]) -> CampaignError:
    """A ``PlanError`` (field ``params.x``, ``rig.motor.y`` or a bare parameter) at its source."""
    section, _, rest = exc.field.partition(".")
    if section not in SECTIONS or not rest:
        section, rest = "params", exc.field
    return CampaignError.at(layers[section].locate(tuple(rest.split("."))), exc.value, exc.allowed)


def resolved_document(campaign: Campaign) -> dict[str, Any]:
    """The campaign with every default and override applied: what ``campaign.yaml`` stores.

    It is itself a valid campaign: planned again (with the same procedure definitions) it gives
    the same runs. The campaign-level ``rig`` and ``controller`` hold every default; a step's
    hold what the step itself changes (so that a ``--set rig.…`` on the stored campaign reaches
    every step that does not); a step's ``params`` hold every parameter but those its grid and
    replicates vary.
    """
    spec, document = campaign.spec, campaign.document
    rig = Layered((document, "rig"), RigConfig().model_dump(mode="json"))
    rig.overlay(spec.rig, document, "rig")
    controller = Layered((document, "controller"), ControllerConfig().model_dump(mode="json"))
    controller.overlay(spec.controller, document, "controller")
    return {
        "name": spec.name, "description": spec.description, "seed": spec.seed,
        "rig": rig.tree, "controller": controller.tree, "reference": spec.reference,
        "steps": [_resolved_step(campaign, i, step) for i, step in enumerate(spec.steps)],
    }


def _resolved_step(campaign: Campaign, i: int, step: StepSpec) -> dict[str, Any]:
    document, definition = campaign.document, campaign.definitions[step.procedure]
    here = f"steps.{i}"
    fields = definition.procedure.Params.model_fields
    defaults = {name: to_jsonable_python(f.get_default(call_default_factory=True)) for name, f in fields.items() if not f.is_required()}
    layers = {"params": Layered((document, ""), defaults), "rig": Layered((document, "")), "controller": Layered((document, ""))}
    layers["params"].overlay(definition.spec.params, definition.document, "params")
    for section in SECTIONS:
        layers[section].overlay(getattr(step, section), document, join(here, section))
    for section, path, _ in varied(step):  # what the grid and replicates vary is theirs alone (schema: set in one place)
        _remove(layers[section].tree, path)
    grid = {kind: {canonical_key(key): values for key, values in getattr(step.grid, kind).items()} for kind in ("product", "zip")}
    if step.grid.random:  # with its seed resolved (the campaign's, if the file gives none); absent without one: older folders' bytes
        grid["random"] = {**{canonical_key(key): step.grid.random[key] for key in step.grid.random_keys()},
                          RANDOM_COUNT: step.grid.random[RANDOM_COUNT], RANDOM_SEED: step.grid.random.get(RANDOM_SEED, campaign.spec.seed)}
    return {"name": step.name, "procedure": step.procedure, "params": layers["params"].tree, "rig": layers["rig"].tree,
            "controller": layers["controller"].tree, "grid": grid, "replicates": step.replicates,
            "acceptance": [gate.model_dump(mode="json", exclude_defaults=True) for gate in step.acceptance],
            **({"store": step.store} if step.store != STORE_TIMESERIES else {})}  # the default left out: older folders' bytes


def _remove(tree: dict[str, Any], path: tuple[str, ...]) -> None:
    """Delete the value at ``path`` in the nested mapping ``tree``, if there is one."""
    found, parent = value_at(tree, path[:-1])
    if found and isinstance(parent, dict):
        parent.pop(path[-1], None)
