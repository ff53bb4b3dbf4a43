"""procedures/*.yaml and each procedure's Params hold the same defaults: the YAML documents the
thesis's protocol, the Params model is what runs, and neither may drift from the other."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rtahs.procedures import registry

PROCEDURES_DIR = Path(__file__).resolve().parents[2] / "procedures"
FILES = sorted(PROCEDURES_DIR.glob("*.yaml"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_each_yaml_default_is_the_params_default(path: Path) -> None:
    definition = yaml.safe_load(path.read_text())
    params_model = registry.PROCEDURES[definition["procedure"]].Params
    stated = definition.get("params") or {}
    validated = params_model.model_validate(stated).model_dump(mode="json")
    assert not [name for name, field in params_model.model_fields.items() if field.is_required()], f"{path.name}: a required field"
    defaults = params_model().model_dump(mode="json")
    assert {name: validated[name] for name in stated} == {name: defaults[name] for name in stated}


def test_every_procedure_has_its_yaml() -> None:
    assert {yaml.safe_load(p.read_text())["procedure"] for p in FILES} == set(registry.PROCEDURES)
