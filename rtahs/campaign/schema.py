"""The campaign document and the procedure-definition document, as validated models.

A campaign (``campaigns/*.yaml``)::

    name: sine_sweep                 # [a-z0-9_-]+, the results folder results/<name>/
    description: "..."
    seed: 20210201                   # int >= 0 (default 0)
    rig: {...}                       # partial RigConfig, merged over the defaults
    controller: {...}                # partial ControllerConfig
    reference: {step: {...}}         # the thesis's values per step, as its procedure's Reference says
    steps:                           # non-empty, unique names
      - name: sweep                  # [a-z0-9_]+
        procedure: sine_sweep        # procedures/<procedure>.yaml
        params: {...}                # over that file's defaults
        rig: {...}                   # per-step rig overrides
        controller: {...}
        grid:
          product: {key: [values]}   # cartesian product, keys in the given order
          zip: {key: [values]}       # equal lengths; combined as product x zip
          random:                    # n draws, combined as product x zip x random (innermost)
            key: {normal: [mean, std]}     # or {uniform: [low, high]}
            n: 20                    # draws (>= 1)
            seed: 7                  # numpy Generator seed (default: the campaign's seed)
        replicates: 1                # > 1 adds params.replicate = 0..n-1
        store: timeseries            # what each run keeps: timeseries (default) or metrics (its metrics
                                     # and tables only: large studies; no figure needs the time series)
        acceptance:                  # gates on the step's summary (GateSpec; docs/report.md)
          - {name: delay, metric: max_abs_delay_ms, where: {compensation: improved_aic}, at_most: 1.0}

A grid key is a dotted path into a run's inputs (``params.mass_kg``, ``rig.tunnel.wind_speed_m_s``,
``controller.compensation.method``); a key that starts with none of these sections is a parameter
(``mass_kg`` is ``params.mass_kg``). The ``rig``/``controller``/``params`` blocks stay plain
mappings here: the plan validates each run's merged values against the real models.

A ``random`` grid draws its values with ``numpy.random.default_rng(seed)``, key by key in the
file's order, each key's n values at once (``Generator.normal(mean, std, n)``,
``Generator.uniform(low, high, n)``): the same file and seed give the same values on any machine,
and a key added after the others leaves their values as they were. Each draw is one grid point
whose values are ordinary run inputs (run ids, resume and the tables' columns as for a listed
value).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, Field, ValidationError

from rtahs.campaign.errors import NO_VALUE, from_validation
from rtahs.campaign.loader import Document, join
from rtahs.acceptance import GATE_TESTS, GateSpec
from rtahs.config import IDENTIFIER, MAX_NAME_CHARS, Model
from rtahs.results.identity import SETTINGS
from rtahs.results.layout import STORE_TIMESERIES, STORES

CAMPAIGN_NAME = r"^[a-z0-9_-]+$"
MAX_RUNS = 10_000  # runs in one campaign (each is planned and prepared before any runs)
MAX_SEED = 2**63 - 1
SECTIONS = ("params", "rig", "controller")
REPLICATE = "replicate"  # the parameter a step's replicates set

NonEmptyList = Annotated[list[Any], Field(min_length=1)]
DISTRIBUTIONS = {"normal": ("mean", "std"), "uniform": ("low", "high")}  # a random grid's distributions and their two numbers
RANDOM_COUNT, RANDOM_SEED = "n", "seed"  # a random grid's reserved keys


@dataclass(frozen=True)
class GridValue:
    """One value a grid point gives one input: ``section`` (params/rig/controller) at ``path``.

    ``key`` is the canonical dotted key (``params.mass_kg``); ``source`` is the value's document
    path relative to its step (``grid.product.mass_kg.2``).
    """

    key: str
    section: str
    path: tuple[str, ...]
    value: Any
    source: str


def grid_key(key: str) -> tuple[str, tuple[str, ...]]:
    """(section, path in the section) of a grid key; a key without a section is a parameter."""
    parts = tuple(key.split("."))
    if len(parts) > 1 and parts[0] in SECTIONS:
        return parts[0], parts[1:]
    return "params", parts


def canonical_key(key: str) -> str:
    """A grid key with its section spelled out (``mass_kg`` -> ``params.mass_kg``)."""
    section, path = grid_key(key)
    return join(section, *path)


class GridSpec(Model):
    product: dict[str, NonEmptyList] = {}
    zip: dict[str, NonEmptyList] = {}
    random: dict[str, Any] = {}  # {key: {normal: [mean, std]} | {uniform: [low, high]}, n: count, seed: int}; _check_grid checks it

    def random_keys(self) -> list[str]:
        """The keys a random grid draws, in the file's order (without ``n`` and ``seed``)."""
        return [key for key in self.random if key not in (RANDOM_COUNT, RANDOM_SEED)]

    def sizes(self) -> list[int]:
        """The number of values of each product axis, then of the zipped lists and of the random draws (if any)."""
        return ([len(values) for values in self.product.values()] + ([len(next(iter(self.zip.values())))] if self.zip else []) +
                ([self.random[RANDOM_COUNT]] if self.random else []))

    def points(self, campaign_seed: int) -> list[tuple[GridValue, ...]]:
        """Every grid point in order: the product's keys vary slowest-first, then the zipped
        values, the random draws innermost (``campaign_seed`` seeds a random grid without ``seed``)."""
        product = [_axis("product", key, values) for key, values in self.product.items()]
        zipped = list(zip(*(_axis("zip", key, values) for key, values in self.zip.items()), strict=True)) or [()]
        random = list(zip(*(_axis("random", key, values) for key, values in self.draws(campaign_seed).items()), strict=True)) or [()]
        return [p + z + r for p in itertools.product(*product) for z in zipped for r in random]

    def draws(self, campaign_seed: int) -> dict[str, list[float]]:
        """The random grid's values per key (module docstring: the order they are drawn in)."""
        if not self.random:
            return {}
        n = self.random[RANDOM_COUNT]
        rng = np.random.default_rng(self.random.get(RANDOM_SEED, campaign_seed))
        values = {}
        for key in self.random_keys():
            (name, (a, b)), = self.random[key].items()
            drawn = rng.normal(a, b, n) if name == "normal" else rng.uniform(a, b, n)
            values[key] = [float(v) for v in drawn]
        return values


def _axis(kind: str, key: str, values: list[Any]) -> list[GridValue]:
    """One axis's grid values; a drawn value's source is its key's line (the draws have none of their own)."""
    section, path = grid_key(key)
    return [GridValue(canonical_key(key), section, path, v, join("grid", kind, key) if kind == "random" else join("grid", kind, key, j))
            for j, v in enumerate(values)]


class StepSpec(Model):
    name: Annotated[str, Field(pattern=IDENTIFIER, max_length=MAX_NAME_CHARS)]
    procedure: Annotated[str, Field(pattern=IDENTIFIER, max_length=MAX_NAME_CHARS)]
    params: dict[str, Any] = {}
    rig: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    grid: GridSpec = GridSpec()
    replicates: Annotated[int, Field(ge=1)] = 1
    acceptance: list[GateSpec] = []
    store: Literal[STORES] = STORE_TIMESERIES  # type: ignore[valid-type]


class CampaignSpec(Model):
    name: Annotated[str, Field(pattern=CAMPAIGN_NAME, max_length=MAX_NAME_CHARS)]
    description: str = ""
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    rig: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    reference: dict[str, Any] = {}
    steps: Annotated[list[StepSpec], Field(min_length=1)]


class ProcedureSpec(Model):
    """A procedure definition (``procedures/<name>.yaml``): a kind and its protocol's defaults."""

    procedure: Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS)]
    description: str = ""
    params: dict[str, Any] = {}


M = TypeVar("M", bound=BaseModel)


def validate_document(model: type[M], document: Document) -> M:
    """``document``'s data as ``model``; the first problem as a ``CampaignError`` at its line."""
    try:
        return model.model_validate(document.data)
    except ValidationError as exc:
        raise from_validation(exc, model, lambda loc: document.locate(join(*loc))) from None


def validate_campaign(document: Document) -> CampaignSpec:
    """The campaign in ``document``: the schema, unique step names and well-formed grids."""
    campaign = validate_document(CampaignSpec, document)
    first_with: dict[str, int] = {}
    total = 0
    for i, step in enumerate(campaign.steps):
        if step.name in first_with:
            raise document.error(f"steps.{i}.name", step.name, f"duplicate step name (step {first_with[step.name]} has it)")
        first_with[step.name] = i
        _check_grid(document, f"steps.{i}.grid", step.grid)
        total = _check_run_count(document, f"steps.{i}", step, total)
        _check_set_once(document, f"steps.{i}", step)
        _check_gates(document, f"steps.{i}.acceptance", step.acceptance)
    _check_sets_reach_runs(document, campaign)
    return campaign


def _check_gates(document: Document, path: str, gates: list[GateSpec]) -> None:
    """Each gate gives exactly one test, a tolerance exactly when its test needs one, a ``within``
    from low to high, and a name no other gate of the step has (a verdict names its gate)."""
    first_with: dict[str, int] = {}
    for j, gate in enumerate(gates):
        here = f"{path}.{j}"
        given = [name for name in GATE_TESTS if getattr(gate, name) is not None]
        if len(given) != 1:
            raise document.error(here, NO_VALUE, f"gives {', '.join(given) or 'no test'}; give exactly one of {', '.join(GATE_TESTS)}")
        needs_tolerance = given[0] in ("reference", "against")
        if needs_tolerance and gate.tolerance is None:
            raise document.error(f"{here}.{given[0]}", getattr(gate, given[0]), "needs a tolerance (the allowed difference)")
        if not needs_tolerance and gate.tolerance is not None:
            raise document.error(f"{here}.tolerance", gate.tolerance, f"{given[0]} takes no tolerance (only reference and against do)")
        if gate.within is not None and not gate.within[0] < gate.within[1]:
            raise document.error(f"{here}.within", gate.within, "must be [lo, hi] with lo < hi")
        if gate.name in first_with:
            raise document.error(f"{here}.name", gate.name, f"duplicate gate name (gate {first_with[gate.name]} of this step has it)")
        first_with[gate.name] = j


def _check_run_count(document: Document, path: str, step: StepSpec, before: int) -> int:
    """The campaign's run count up to this step (``before`` it), counted from the list lengths
    before any grid point exists; more than ``MAX_RUNS`` is refused with the count."""
    factors = step.grid.sizes() + ([step.replicates] if step.replicates > 1 else [])
    runs = math.prod(factors)
    if before + runs > MAX_RUNS:
        how = " x ".join(map(str, factors)) + " = " if len(factors) > 1 else ""
        where = join(path, "grid") if step.grid.sizes() else join(path, "replicates")
        earlier = f", {before + runs} with the steps before it" if before else ""
        raise document.error(where, NO_VALUE, f"expands to {how}{runs} runs{earlier}; a campaign may have at most {MAX_RUNS} runs")
    return before + runs


def varied(step: StepSpec) -> list[tuple[str, tuple[str, ...], str]]:
    """What a step's runs get from its grid and replicates, not from its blocks: (section, path in
    the section, the varying entry's path relative to the step), e.g. ``("params", ("mass_kg",),
    "grid.product.mass_kg")``; ``replicates`` > 1 varies ``params.replicate``."""
    entries = [(*grid_key(key), join("grid", kind, key)) for kind, axes in (("product", step.grid.product), ("zip", step.grid.zip),
                                                                           ("random", step.grid.random_keys())) for key in axes]
    return entries + ([("params", (REPLICATE,), "replicates")] if step.replicates > 1 else [])


def value_at(tree: Any, parts: tuple[str, ...]) -> tuple[bool, Any]:
    """(found, value) of the nested mapping ``tree`` at ``parts``."""
    for part in parts:
        if not isinstance(tree, dict) or part not in tree:
            return False, None
        tree = tree[part]
    return True, tree


def _made_by_set(document: Document, path: str, other: str) -> bool:
    """Whether a ``--set`` supplied ``path`` and not ``other``: a clash between the two is the ``--set``'s."""
    return bool(document.locate(path).entry) and not document.locate(other).entry


def _check_set_once(document: Document, path: str, step: StepSpec) -> None:
    """An input the step's grid (or replicates) varies must not also be set in the step's own
    block, nor be varied by both the grid and ``replicates``: one would silently win
    (``--set steps.0.params.mass_kg=20`` on a mass grid would change nothing). The error is at
    whichever of the two a ``--set`` made, else at the block (or the grid key)."""
    entries = varied(step)
    replicate_grid = next((source for section, parts, source in entries if (section, parts) == ("params", (REPLICATE,)) and source != "replicates"),
                          None)
    if step.replicates > 1 and replicate_grid is not None:
        raise document.error(join(path, replicate_grid), NO_VALUE, f"varies params.replicate, which {join(path, 'replicates')} = "
                                                                   f"{step.replicates} sets too: use one of the two")
    for section, parts, source in entries:
        found, value = value_at(getattr(step, section), parts)
        if not found:
            continue
        block, grid = join(path, section, *parts), join(path, source)
        if _made_by_set(document, grid, block):
            raise document.error(grid, NO_VALUE, f"varies {join(section, *parts)}, which {block} sets too ({document.locate(block)}): "
                                                 "set it in one place")
        raise document.error(block, value, f"is also varied by {grid}: set it in one place")


def _leaf_paths(value: Any, parts: tuple[str, ...]) -> list[tuple[str, ...]]:
    """The paths of every leaf of ``value`` placed at ``parts`` (``parts`` itself unless a non-empty mapping)."""
    if isinstance(value, dict) and value:
        return [leaf for key, item in value.items() for leaf in _leaf_paths(item, parts + (str(key),))]
    return [parts]


def _shadow(step: StepSpec, section: str, leaf: tuple[str, ...]) -> tuple[str, str] | None:
    """How ``step`` overrides the campaign-level ``section`` setting at ``leaf``: (what it does,
    where relative to the step), or None if the campaign's value reaches its runs."""
    for kind, parts, source in varied(step):
        if kind == section and leaf[: len(parts)] == parts:
            return f"varies {join(section, *parts)}", source
    block = getattr(step, section)
    for n in range(1, len(leaf) + 1):  # the step's block replaces the leaf, or a non-mapping above it
        found, value = value_at(block, leaf[:n])
        if not found:
            return None
        if n == len(leaf) or not isinstance(value, dict):
            return f"sets {join(section, *leaf[:n])}", join(section, *leaf[:n])
    return None


def _check_sets_reach_runs(document: Document, campaign: CampaignSpec) -> None:
    """A ``--set`` of a campaign-level rig or controller setting that a step varies, or sets in
    its own block, would not reach that step's runs (in part, for a mapping): refused, naming the
    step (a silent no-op is worse than an error)."""
    for field in document.overrides:
        section, _, rest = field.partition(".")
        if section not in SETTINGS:
            continue
        _, value = value_at(document.data, tuple(field.split(".")))
        for leaf in _leaf_paths(value, tuple(rest.split(".")) if rest else ()):
            for i, step in enumerate(campaign.steps):
                shadow = _shadow(step, section, leaf)
                if shadow is not None:
                    what, where = shadow
                    part = "" if join(section, *leaf) == field else f"its {join(section, *leaf)} "  # a mapping's leaf
                    raise document.error(field, NO_VALUE, f"{part}would not reach the runs of step {step.name!r}, "
                                                          f"which {what} itself (steps.{i}.{where}): change that instead")


def _check_grid(document: Document, path: str, grid: GridSpec) -> None:
    _check_random(document, join(path, "random"), grid)
    seen: dict[str, str] = {}
    for kind, axes in (("product", grid.product), ("zip", grid.zip), ("random", grid.random_keys())):
        for key in axes:
            where = join(path, kind, key)
            if not all(key.split(".")):
                raise document.error(where, NO_VALUE, "a grid key is a dotted path like params.mass_kg or rig.tunnel.wind_speed_m_s")
            canonical = canonical_key(key)
            if canonical in seen:
                first = join(path, seen[canonical])
                if _made_by_set(document, first, where):
                    raise document.error(first, NO_VALUE, f"varies {canonical} again (already varied by {join(kind, key)})")
                raise document.error(where, NO_VALUE, f"varies {canonical} again (already varied by {seen[canonical]})")
            seen[canonical] = join(kind, key)
    lengths = {key: len(values) for key, values in grid.zip.items()}
    first = next(iter(lengths), None)
    for key, n in lengths.items():
        if n != lengths[first]:
            raise document.error(join(path, "zip", key), NO_VALUE,
                                 f"has {n} values; zipped lists must have equal lengths ({first} has {lengths[first]})")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_random(document: Document, path: str, grid: GridSpec) -> None:
    """A random grid: a count ``n`` >= 1, an optional ``seed``, and at least one key whose value is
    one distribution with its two numbers (a std >= 0, a low below the high)."""
    if not grid.random:
        return
    allowed = ", ".join(f"{{{name}: [{a}, {b}]}}" for name, (a, b) in DISTRIBUTIONS.items())
    n = grid.random.get(RANDOM_COUNT, NO_VALUE)
    if n is NO_VALUE:
        raise document.error(path, NO_VALUE, f"needs {RANDOM_COUNT}: the number of draws (an integer >= 1)")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_RUNS:
        raise document.error(join(path, RANDOM_COUNT), n, f"the number of draws: an integer from 1 to {MAX_RUNS}")
    seed = grid.random.get(RANDOM_SEED, 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise document.error(join(path, RANDOM_SEED), seed, f"an integer from 0 to {MAX_SEED} (default: the campaign's seed)")
    if not grid.random_keys():
        raise document.error(path, NO_VALUE, f"draws nothing: give a key (a setting like rig.motor.transport_delay_ms) and {allowed}")
    for key in grid.random_keys():
        where = join(path, key)
        spec = grid.random[key]
        if not isinstance(spec, dict) or len(spec) != 1:
            raise document.error(where, spec, f"one distribution: {allowed}")
        (name, numbers), = spec.items()
        if name not in DISTRIBUTIONS:
            raise document.error(join(where, str(name)), NO_VALUE, f"unknown distribution {name!r}; allowed: {', '.join(DISTRIBUTIONS)}")
        first, second = DISTRIBUTIONS[name]
        at = join(where, name)
        if not isinstance(numbers, list) or len(numbers) != 2 or not all(map(_is_number, numbers)):
            raise document.error(at, numbers, f"two finite numbers [{first}, {second}]")
        if name == "normal" and numbers[1] < 0:
            raise document.error(join(at, 1), numbers[1], "the standard deviation must be >= 0")
        if name == "uniform" and not numbers[0] < numbers[1]:
            raise document.error(at, numbers, "[low, high] with low < high")


JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
TAKEN_VALUE = "TakenValue"


def _allow_taken_values(defs: dict[str, Any]) -> None:
    """Let every field of the rig, controller and parameter models in ``defs`` (all they hold
    yet) be a value taken from an earlier step, ``{from: <step>.<metric>}`` (``campaign.taken``);
    a field that is itself a model keeps its schema. Where such a value may stand (a step's
    blocks only, after the step it names) is the loader's to say."""
    for definition in defs.values():
        for name, field in definition.get("properties", {}).items():
            if not (set(field) <= {"$ref", "description", "default", "title"} and "$ref" in field):
                definition["properties"][name] = {"anyOf": [field, {"$ref": f"#/$defs/{TAKEN_VALUE}"}]}
    defs[TAKEN_VALUE] = {"type": "object", "properties": {"from": {"type": "string", "pattern": r"^[a-z0-9_]+\.[a-z0-9_]+$"},
                                                          "scale": {"type": "number"}},
                         "required": ["from"], "additionalProperties": False,
                         "description": "A value taken from an earlier step's result: {from: <step>.<metric>, scale: factor (optional)}"}


def campaign_json_schema(params: dict[str, type[BaseModel]]) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of campaign files as users write them, for editors.

    From the models that validate a campaign (``CampaignSpec``, ``RigConfig``,
    ``ControllerConfig`` and, per procedure file name in ``params``, its kind's ``Params``), so it
    says what they say: the campaign's and every step's ``rig``/``controller`` blocks are the rig
    and controller models (every field optional: each has a default), a step's ``params`` are its
    procedure's (optional too: the procedure file gives defaults), ``include:`` is a list of
    campaign files, and a file with ``include:`` needs no ``steps``. What the schema cannot see
    (bounds that depend on other values, grid keys, ``reference:`` contents) stays the loader's.
    """
    from rtahs.config import ControllerConfig, RigConfig

    defs: dict[str, Any] = {}

    def ref(model: type[BaseModel]) -> dict[str, Any]:
        schema = model.model_json_schema(ref_template="#/$defs/{model}")
        for name, definition in schema.pop("$defs", {}).items():
            if defs.setdefault(name, definition) != definition:
                raise ValueError(f"two models named {name} in the campaign schema")
        schema.pop("required", None)  # defaults come from the rig, the controller or the procedure file
        defs[model.__name__] = schema
        return {"$ref": f"#/$defs/{model.__name__}"}

    settings = {"rig": ref(RigConfig), "controller": ref(ControllerConfig)}
    step_params = {name: ref(model) for name, model in sorted(params.items())}
    _allow_taken_values(defs)
    root = CampaignSpec.model_json_schema(ref_template="#/$defs/{model}")
    defs.update(root.pop("$defs"))
    step = defs["StepSpec"]
    step["properties"].update(settings)
    step["allOf"] = [{"if": {"properties": {"procedure": {"const": name}}, "required": ["procedure"]},
                      "then": {"properties": {"params": schema}}} for name, schema in step_params.items()]
    root["properties"].update(settings)
    root["properties"]["include"] = {"type": "array", "items": {"type": "string", "pattern": r"\.ya?ml$"},
                                     "description": "Campaign files whose steps and references come first, in order"}
    root["required"] = ["name"]
    root["anyOf"] = [{"required": ["steps"]}, {"required": ["include"]}]
    return {"$schema": JSON_SCHEMA_DIALECT, "$id": "https://rtahs.invalid/campaign.schema.json", **root, "$defs": defs}
