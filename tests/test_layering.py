"""The import order of docs/architecture.md, enforced: the import-linter contracts of pyproject.toml."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import rtahs

PACKAGE = Path(rtahs.__file__).parent
PYPROJECT = PACKAGE.parent / "pyproject.toml"
LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"]


def _lint(root: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the package at ``root`` with this repository's contracts."""
    return subprocess.run([*LINT, "--no-cache", str(PYPROJECT)], cwd=root, capture_output=True, text=True, check=False,
                          env={**os.environ, "PYTHONPATH": str(root)}, timeout=120)


def _contracts() -> dict[str, dict]:
    return {c["id"]: c for c in tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]}


def _top_level() -> set[str]:
    return {f"rtahs.{p.stem if p.is_file() else p.name}" for p in PACKAGE.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}


def test_every_contract_is_kept() -> None:
    done = _lint(PACKAGE.parent)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


def test_the_layers_and_forbidden_lists_name_every_module_of_rtahs() -> None:
    contracts, modules = _contracts(), _top_level()
    layered = {name.strip() for layer in contracts["layers"]["layers"] for name in layer.split("|")}
    assert layered == modules  # a new module must be given its place
    for source, allowed in (("control", {"rtahs.channels", "rtahs.config"}), ("analysis", set())):
        assert set(contracts[source]["forbidden_modules"]) == modules - allowed - {f"rtahs.{source}"}


def test_a_forbidden_import_breaks_its_contract(tmp_path: Path) -> None:
    copy = tmp_path / "rtahs"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    with open(copy / "control" / "integrator.py", "a") as source:
        source.write("\nimport rtahs.rig.simulated  # noqa: E402\n")
    done = _lint(tmp_path)
    assert done.returncode == 1
    assert "the real-time core imports nothing of rtahs but channels and config BROKEN" in done.stdout
    assert "rtahs layers, top to bottom BROKEN" in done.stdout


def test_validating_a_campaign_imports_no_loop_nor_controller() -> None:
    """What ``rtahs validate`` does (load, plan every run, check every rig configuration) imports
    neither the loop nor the controller nor a rig's kernels: the registry imports only the backends'
    checks (``rtahs.rig.checks``)."""
    code = ("import sys\nfrom rtahs.campaign.plan import load_campaign, plan_runs\n"
            "runs = plan_runs(load_campaign('campaigns/thesis.yaml'))\n"
            "print(len(runs), ' '.join(sorted(m for m in sys.modules if m.startswith('rtahs.'))))")
    done = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True, check=True, timeout=300)
    count, loaded = done.stdout.split(" ", 1)
    assert int(count) > 0
    assert {"rtahs.execution", "rtahs.control.loop", "rtahs.control.compensation", "rtahs.control.ats", "rtahs.control.safety"}.isdisjoint(loaded.split())
    assert "rtahs.rig.checks" in loaded.split()  # the backends' checks ran (lazily, by the registry)
    assert {"rtahs.rig.simulated", "rtahs.rig.conventional", "rtahs.rig.tunnel"}.isdisjoint(loaded.split())  # no kernel module
