"""The rig registry: each backend implements the protocol its capabilities name, and no code
outside the registry compares a rig kind with a string."""

from __future__ import annotations

import re
from pathlib import Path
from typing import get_args

import pytest

import rtahs
from rtahs.config import RigConfig
from rtahs.rig.base import PlanRig, Rig
from rtahs.rig.registry import BACKENDS, CAMPAIGN_KINDS, backend, build_rig

PACKAGE = Path(rtahs.__file__).parent
REGISTRY = PACKAGE / "rig" / "registry.py"
KIND = "|".join(re.escape(kind) for kind in BACKENDS)
# a kind compared (==, !=, in, not in) with a string, or a tuple/set/list of kinds
COMPARISONS = (re.compile(rf"""[=!]=\s*["']({KIND})["']"""), re.compile(rf"""["']({KIND})["']\s*[=!]="""),
               re.compile(r"""rig(\.|_)kind\s+(not\s+)?in\s"""), re.compile(rf"""\(\s*["']({KIND})["']\s*,\s*["']({KIND})["']"""))


@pytest.mark.parametrize("kind", CAMPAIGN_KINDS)
def test_each_campaign_backend_builds_the_protocol_its_stepping_names(kind: str) -> None:
    rig = build_rig(RigConfig(kind=kind), 0.002)
    capabilities = backend(kind)
    assert rig.kind == kind
    assert isinstance(rig, {"tick": Rig, "plan": PlanRig}[capabilities.stepping])
    assert not isinstance(rig, {"tick": PlanRig, "plan": Rig}[capabilities.stepping])


def test_config_accepts_exactly_the_campaign_kinds() -> None:
    assert get_args(RigConfig.model_fields["kind"].annotation) == CAMPAIGN_KINDS
    assert "replay" in BACKENDS and "replay" not in CAMPAIGN_KINDS  # built from a run folder, not named by a campaign


def test_an_unknown_kind_names_the_known_ones() -> None:
    with pytest.raises(KeyError, match="known: simulated, conventional"):
        backend("hardware")


def test_no_rig_kind_is_compared_as_a_string_outside_the_registry() -> None:
    found = [f"{path.relative_to(PACKAGE.parent)}:{n}: {line.strip()}"
             for path in sorted(PACKAGE.rglob("*.py")) if path != REGISTRY
             for n, line in enumerate(path.read_text().splitlines(), 1)
             if any(pattern.search(line) for pattern in COMPARISONS)]
    assert found == []


def test_the_grep_finds_a_comparison() -> None:  # the patterns above do catch what they are for
    for line in ('if rig.kind == "conventional":', 'x = "simulated" != kind', 'if run.rig.kind not in PARALLEL:',
                 'PARALLEL = ("simulated", "conventional")'):
        assert any(pattern.search(line) for pattern in COMPARISONS), line


def test_the_servable_kinds_follow_from_the_capabilities() -> None:
    from rtahs.rig.registry import SERVABLE_KINDS, servable

    expected = [kind for kind, b in BACKENDS.items() if b.stepping == "tick" and b.in_campaigns and not b.networked and not b.interlock]
    assert list(SERVABLE_KINDS) == expected == ["simulated"]  # docs/remote-rig.md says so
    assert servable("simulated") is backend("simulated")
    with pytest.raises(ValueError, match="serves a rig stepped tick by tick .*: simulated$"):
        servable("conventional")
