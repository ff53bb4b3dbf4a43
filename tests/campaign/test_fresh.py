"""``--fresh`` deletes only what rtahs wrote (its manifest), in process on the fake procedures of conftest.

* every file a session writes (with ``--jobs 1`` and ``2``) is claimed in ``manifest.jsonl``;
* a folder holding anything rtahs did not write (a note, a symbolic link, a file of a folder
  made before manifests, one inside a run's folder) makes ``--fresh`` exit 2 with one line
  naming it, and nothing at all is deleted;
* ``--dry-run --fresh`` lists exactly what ``--fresh`` deletes and deletes nothing;
* a normal ``--fresh`` deletes rtahs's files, a killed writer's temporaries and empty folders,
  and gives the same bytes as a first run.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rtahs.results.layout import MANIFEST
from rtahs.results import manifest
from rtahs.campaign.compare import differences
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.results.store import PARTIAL_SUFFIX
from rtahs.cli import app

cli = CliRunner()
OUT = Path("results") / "basic"


def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root`` (not following links): file -> sha256, link -> its target, folder -> ``/``."""
    entries = {}
    for path in sorted(root.rglob("*")):
        name = str(path.relative_to(root))
        if path.is_symlink():
            entries[name] = f"-> {os.readlink(path)}"
        elif path.is_dir():
            entries[name] = "/"
        else:
            entries[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return entries


@pytest.fixture
def finished(project, write_campaign, basic) -> Path:
    """The basic campaign run once into results/basic (via the CLI); returns that folder."""
    write_campaign(basic)
    result = cli.invoke(app, ["campaign", "test.yaml", "--out", "results"])
    assert result.exit_code == 0, result.output
    return project / OUT


def fresh(*extra: str):
    return cli.invoke(app, ["campaign", "test.yaml", "--out", "results", "--fresh", *extra])


@pytest.mark.parametrize("jobs", [1, 2])
def test_every_file_a_session_writes_is_claimed(project, write_campaign, basic, jobs):
    campaign = load_campaign(write_campaign(basic))
    out = project / "results" / "basic"
    assert run_campaign(campaign, plan_runs(campaign), out, progress=False, jobs=jobs).exit_code == 0
    files = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert len(files) > 20 and {"journal.jsonl", MANIFEST} <= files
    claimed = manifest.claimed(out)
    assert files - {"journal.jsonl", MANIFEST} <= claimed
    gone = claimed - files  # claimed, then removed by rtahs itself: each run's streamed partial time series
    assert gone and all(name.endswith(PARTIAL_SUFFIX) for name in gone), gone


@pytest.mark.parametrize("foreign", ["notes.txt", "runs/notes.txt", "summary/free_extra.csv", "runs/RUN/notes.txt", "link",
                                     "runs/RUN/timeseries.parquet"])
def test_fresh_refuses_a_folder_holding_a_file_rtahs_did_not_write(finished, foreign):
    run_id = next((finished / "runs").iterdir()).name
    relative = foreign.replace("RUN", run_id)
    path = finished / relative
    if foreign == "link":
        target = finished.parent / "elsewhere.txt"
        target.write_text("not rtahs's\n")
        path.symlink_to(target)
    elif path.exists():  # a claimed file replaced by a link: no longer what rtahs wrote
        path.unlink()
        path.symlink_to(finished / "runs.parquet")
    else:
        path.write_text("a colleague's note\n")
    before = snapshot(finished.parent)
    for extra in ([], ["--dry-run"]):
        result = fresh(*extra)
        assert result.exit_code == 2, result.output
        assert result.stderr.splitlines() == [
            f"{OUT}: --fresh deletes only what rtahs wrote, and {OUT / relative} is not (not in its {MANIFEST}); "
            "nothing was deleted: move it away, or delete the folder yourself"]
        assert "Traceback" not in result.output
        assert result.stdout == ""  # refused before any run is listed as deleted by --fresh
        assert snapshot(finished.parent) == before  # the file, and everything else, still there


def test_fresh_refuses_a_folder_made_before_manifests(finished):
    (finished / MANIFEST).unlink()
    before = snapshot(finished)
    result = fresh()
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"{OUT}: --fresh deletes only what rtahs wrote, and {OUT / 'campaign.yaml'} is not (the folder has no {MANIFEST}: "
        "made by an older rtahs, or not by rtahs); nothing was deleted: move it away, or delete the folder yourself"]
    assert snapshot(finished) == before


def test_dry_run_fresh_lists_what_fresh_deletes_and_deletes_nothing(finished):
    (finished / "runs" / "0000000000000000").mkdir()  # an empty folder (a run killed before its first file)
    before = snapshot(finished)
    listed = fresh("--dry-run")
    assert listed.exit_code == 0, listed.output
    assert snapshot(finished) == before
    lines = listed.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("--fresh deletes "))
    paths = [line.removeprefix("  delete  ") for line in lines[header + 1:]]
    assert all(line.startswith("  delete  ") for line in lines[header + 1:])
    expected = {name for name, kind in before.items() if kind != "/"} | {f"{name}/" for name, kind in before.items() if kind == "/"}
    assert set(paths) == expected and len(paths) == len(expected)
    assert lines[header] == f"--fresh deletes {len(paths)} paths in {OUT} (what rtahs wrote there; the lock stays while held)"
    assert paths.index(MANIFEST) < paths.index("runs/") and paths[-1].endswith("/")  # files first, the manifest last of them


def test_fresh_deletes_what_rtahs_wrote_and_gives_the_bytes_of_a_first_run(finished, project):
    first = project / "first"
    finished.rename(first)
    assert fresh().exit_code == 0  # into an empty results/basic: nothing to delete
    records = (finished / MANIFEST).read_bytes().count(b"\n")
    leftover = finished / "summary" / ".free.csv.k2j4h6x8.tmp"  # a killed writer's temporary beside a claimed file
    leftover.write_text("half")
    (finished / "runs" / "0000000000000000").mkdir()
    again = fresh()
    assert again.exit_code == 0, again.output
    assert not leftover.exists() and not (finished / "runs" / "0000000000000000").exists()
    assert differences(first, finished) == []
    assert (finished / MANIFEST).read_bytes().count(b"\n") == records  # a new manifest: one session's claims

