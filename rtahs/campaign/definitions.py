"""Procedure definitions: ``procedures/<name>.yaml``, the thesis's protocols with their defaults.

Each file names a procedure kind (a key of ``rtahs.procedures.registry.PROCEDURES``), describes
the protocol and sets defaults for the kind's ``Params``; campaign steps refer to it by file
name. The directory is ``--procedures DIR`` when given, else the first that exists of
``<campaign dir>/../procedures`` and ``./procedures``, else the built-in procedures shipped with
the package (``rtahs/procedures/builtin``, a link to the repository's ``procedures/``), so a campaign
anywhere can use the thesis's protocols.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rtahs.campaign.errors import CampaignError, bounds_at, interval, unit_of
from rtahs.campaign.loader import Document, load_document
from rtahs.campaign.schema import ProcedureSpec, validate_document
from rtahs.procedures import registry
from rtahs.procedures.base import Procedure

PROCEDURES_DIR = "procedures"
BUILTIN_PROCEDURES = Path(__file__).resolve().parents[1] / "procedures" / "builtin"  # package data: the thesis's protocols

@dataclass(frozen=True)
class ProcedureDefinition:
    """One procedures/*.yaml: its file name, validated content, document (for lines) and kind."""

    name: str
    spec: ProcedureSpec
    document: Document
    procedure: Procedure


@dataclass(frozen=True)
class ParameterRow:
    name: str
    unit: str
    default: Any  # the definition's default, else the kind's; REQUIRED if neither
    description: str
    allowed: str = ""  # the range its type allows, with the unit: (0, 3600] s


REQUIRED = "(required)"


def find_procedures_dir(campaign_file: Path | None = None, override: Path | None = None) -> Path:
    """``override``, else the first directory of ``<campaign dir>/../procedures`` (with a
    ``campaign_file``) and ``./procedures``, else ``BUILTIN_PROCEDURES``; relative to the working
    directory when it is below it (error lines name the file as the user sees it)."""
    if override is not None:
        return override
    candidates = ([campaign_file.resolve().parent.parent / PROCEDURES_DIR] if campaign_file is not None else []) + [Path(PROCEDURES_DIR)]
    directory = next((path for path in candidates if path.is_dir()), BUILTIN_PROCEDURES)
    try:
        return directory.resolve().relative_to(Path.cwd())
    except ValueError:
        return directory


def available(directory: Path) -> list[str]:
    """Names of the definitions in ``directory`` (file names without ``.yaml``), sorted; a
    directory the system cannot look into (its name too long) is a ``CampaignError``."""
    try:
        return sorted(p.stem for p in directory.glob("*.yaml") if p.is_file())
    except OSError as exc:
        raise CampaignError(str(directory), None, "", allowed=f"cannot read the procedures directory: {exc.strerror or exc}") from None


def load_definition(directory: Path, name: str) -> ProcedureDefinition:
    """``directory/<name>.yaml``, validated, with its kind looked up in the registry."""
    document = load_document(directory / f"{name}.yaml")
    spec = validate_document(ProcedureSpec, document)
    procedure = registry.PROCEDURES.get(spec.procedure)
    if procedure is None:
        raise document.error("procedure", spec.procedure, f"unknown procedure kind; allowed: {', '.join(sorted(registry.PROCEDURES))}")
    return ProcedureDefinition(name, spec, document, procedure)


def parameter_rows(definition: ProcedureDefinition) -> list[ParameterRow]:
    """Every parameter of the definition's kind with its unit and effective default."""
    rows = []
    for name, field in definition.procedure.Params.model_fields.items():
        if name in definition.spec.params:
            default = definition.spec.params[name]
        else:
            default = REQUIRED if field.is_required() else field.get_default(call_default_factory=True)
        rows.append(ParameterRow(name, unit_of(name), default, field.description or "", interval(*bounds_at(definition.procedure.Params, (name,)))))
    return rows


def load_all(directory: Path) -> list[ProcedureDefinition]:
    """Every definition in ``directory``; a broken one raises ``CampaignError``."""
    names = available(directory)  # first: it refuses a name the system cannot look up
    if not directory.is_dir():
        raise CampaignError(str(directory), None, "", allowed="no procedures directory")
    return [load_definition(directory, name) for name in names]
