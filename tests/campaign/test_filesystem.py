"""No tracebacks, whatever the file system does: ``python -m rtahs.cli`` in a subprocess, for real.

For each case (a full disk at many moments, a read-only folder, a file where a folder should be,
a name too long, a symbolic link or fifo where the journal, lock or manifest should be, a standard
output that is closed or piped into ``head``, Ctrl-C while starting up, a corrupt compile cache):
one line on stderr, a documented exit code, no ``Traceback``, nothing half-written
(``compare.unreadable``), a journal of whole lines, and, once the cause is gone, the same command
resumes to the same bytes as a campaign nothing happened to (``compare.differences``).

The full-disk and read-only cases mount a tmpfs (``mount -t tmpfs -o size=...``) and are skipped
where the tests cannot mount (not root).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from rtahs.campaign.compare import differences, unreadable

FV = """\
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 4.0, damping_pct: 6.0, initial_displacement_mm: 5.0,
             duration_s: 1.5, lead_in_s: 0.3, hold_s: 0.1}
"""
TINY = """\
    name: tiny
    seed: 3
    steps:
      - name: free
        procedure: fv
        grid:
          product:
            mass_kg: [15.0, 20.0]
"""
# two runs the safety layer stops (a NaN lift reading), each printed as it ends, then a good one
FAULTY = """\
    name: faulty
    seed: 3
    steps:
      - name: nan
        procedure: fv
        rig: {faults: [{kind: sensor_dropout, channel: force_lift_n, at_s: 0.5, duration_s: 0.2}]}
        grid:
          product:
            mass_kg: [15.0, 20.0]
      - name: good
        procedure: fv
"""
EXIT_FAILED, EXIT_FILESYSTEM, EXIT_INTERRUPTED, EXIT_OUTPUT_CLOSED = 1, 3, 130, 141
FILESYSTEM_ERROR = "rtahs: file system error: "
OUTPUT_CLOSED = "rtahs: standard output is closed (a pipe whose reader left, e.g. | head): stopped; what finished is kept"


def write_lab(root: Path) -> Path:
    (root / "procedures").mkdir(parents=True)
    (root / "campaigns").mkdir()
    (root / "procedures" / "fv.yaml").write_text(textwrap.dedent(FV))
    for name, text in (("tiny", TINY), ("faulty", FAULTY)):
        (root / "campaigns" / f"{name}.yaml").write_text(textwrap.dedent(text))
    return root


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "rtahs.cli", *args]


def rtahs(lab: Path, *args: str, timeout: float = 180, **options) -> subprocess.CompletedProcess:
    options.setdefault("stdout", subprocess.PIPE)
    return subprocess.run(command(*args), cwd=lab, stderr=subprocess.PIPE, text=True, timeout=timeout, **options)


def campaign(lab: Path, out: Path, name: str = "tiny", *extra: str) -> subprocess.CompletedProcess:
    return rtahs(lab, "campaign", f"{name}.yaml", "--out", str(out), *extra)


def one_line(result: subprocess.CompletedProcess, code: int, *fragments: str) -> str:
    """Assert ``result`` exited ``code`` with exactly one line on stderr holding ``fragments``, no traceback."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == code, (result.returncode, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1, lines
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def consistent(folder: Path) -> None:
    """Nothing half-written, a journal of whole lines only, no lock left behind."""
    assert unreadable(folder) == []
    journal = folder / "journal.jsonl"
    if journal.exists():
        data = journal.read_bytes()
        assert data.endswith(b"\n") or not data
        for line in data.splitlines():
            assert isinstance(json.loads(line), dict)
    assert not (folder / "lock").exists()


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_lab(tmp_path_factory.mktemp("lab"))


@pytest.fixture(scope="module")
def reference(lab: Path) -> Path:
    """The tiny campaign, run once with nothing in its way."""
    done = campaign(lab, lab / "reference")
    assert done.returncode == 0, done.stderr
    return lab / "reference" / "tiny"


@pytest.fixture(scope="module")
def faulty_reference(lab: Path) -> Path:
    done = campaign(lab, lab / "reference", "faulty")
    assert done.returncode == EXIT_FAILED, done.stderr
    return lab / "reference" / "faulty"


def mount(path: Path, options: str) -> None:
    """Mount (or with ``remount,...`` remount) a tmpfs at ``path``; skip the test where that is not allowed."""
    path.mkdir(exist_ok=True)
    args = ["mount", "-o", options, str(path)] if options.startswith("remount") else ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)]
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=30)
    except OSError as error:
        pytest.skip(f"cannot mount a tmpfs: {error}")
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs: {done.stderr.strip()}")


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A folder a test may mount a tmpfs on (``mount``); unmounted afterwards."""
    point = tmp_path / "mnt"
    yield point
    subprocess.run(["umount", "-l", str(point)], capture_output=True)


# --- a full disk, a read-only folder -------------------------------------------------------------

@pytest.mark.parametrize("size_k, jobs", [(4, 1), (8, 1), (64, 1), (64, 2), (128, 1), (256, 1), (256, 2), (400, 1)])
def test_a_full_disk_at_any_moment_is_one_line_and_resumes_to_the_same_bytes(lab, reference, tmpfs, size_k, jobs):
    """The results (~0.5 MB) fill the tmpfs at a different moment for each size; on the machine
    this was written on: the first claim in the manifest, campaign.yaml, the first time series,
    runs.parquet, a figure, the report's index.html. With ``--jobs 2`` the time series and the
    figures fail in worker processes. The line names the file."""
    mount(tmpfs, f"size={size_k}k")
    full = campaign(lab, tmpfs, "tiny", "--jobs", str(jobs))
    out = tmpfs / "tiny"
    one_line(full, EXIT_FILESYSTEM, f"{FILESYSTEM_ERROR}{out}/", ": No space left on device", "run the same command again")
    consistent(out)
    mount(tmpfs, "remount,size=64m")  # the cause is gone
    resumed = campaign(lab, tmpfs)
    assert resumed.returncode == 0, resumed.stderr
    assert "Traceback" not in resumed.stderr
    assert differences(reference, out) == []


def test_a_read_only_folder_is_one_line_and_kept_runs_survive(lab, reference, tmpfs):
    mount(tmpfs, "size=64m")
    shutil.copytree(reference, tmpfs / "tiny")
    mount(tmpfs, "remount,ro")
    refused = campaign(lab, tmpfs)
    one_line(refused, EXIT_FILESYSTEM, FILESYSTEM_ERROR, str(tmpfs / "tiny" / "lock"), "Read-only file system")
    listed = campaign(lab, tmpfs, "tiny", "--dry-run")  # reading is fine
    assert listed.returncode == 0 and "2 keep" in listed.stdout, listed.stderr
    mount(tmpfs, "remount,rw")
    resumed = campaign(lab, tmpfs)
    assert resumed.returncode == 0 and "2 finished (2 kept from before)" in resumed.stdout, resumed.stderr
    assert differences(reference, tmpfs / "tiny") == []


# --- files where folders should be, names too long ------------------------------------------------

def test_a_file_where_the_results_folder_should_be(lab, tmp_path):
    blocker = tmp_path / "out"
    blocker.write_text("not a folder\n")
    one_line(campaign(lab, blocker), EXIT_FILESYSTEM, FILESYSTEM_ERROR, str(blocker / "tiny"), "Not a directory")
    assert blocker.read_text() == "not a folder\n"


def test_a_file_where_the_runs_folder_should_be_then_resumes(lab, reference, tmp_path):
    out = tmp_path / "out" / "tiny"
    out.mkdir(parents=True)
    (out / "runs").write_text("in the way\n")
    one_line(campaign(lab, tmp_path / "out"), EXIT_FILESYSTEM, FILESYSTEM_ERROR, str(out / "runs"))
    consistent(out)
    (out / "runs").unlink()
    assert campaign(lab, tmp_path / "out").returncode == 0
    assert differences(reference, out) == []


def test_a_name_too_long(lab, tmp_path):
    out = tmp_path / ("x" * 300)
    one_line(campaign(lab, out), EXIT_FILESYSTEM, FILESYSTEM_ERROR, "File name too long", "choose a shorter path or name")
    assert list(tmp_path.iterdir()) == []


# --- links and fifos where rtahs keeps its state ----------------------------------------------------

@pytest.mark.parametrize("name, kind", [("journal.jsonl", "link"), ("journal.jsonl", "fifo"), ("lock", "link"),
                                        ("lock", "dangling"), ("lock", "fifo"), ("manifest.jsonl", "link")])
def test_a_link_or_fifo_for_the_journal_lock_or_manifest_is_never_followed(lab, tmp_path, name, kind):
    out = tmp_path / "out" / "tiny"
    out.mkdir(parents=True)
    target = tmp_path / "target.txt"
    if kind == "fifo":
        os.mkfifo(out / name)
    else:
        if kind == "link":
            target.write_text("someone else's file\n")
        (out / name).symlink_to(target)
    one_line(campaign(lab, tmp_path / "out"), EXIT_FILESYSTEM, FILESYSTEM_ERROR, str(out / name), "not a regular file")
    assert target.read_text() == "someone else's file\n" if kind == "link" else not target.exists()
    assert [problem for problem in unreadable(out) if not problem.startswith(f"{name}:")] == []  # (the planted one aside)
    assert "Traceback" not in campaign(lab, tmp_path / "out", "tiny", "--dry-run").stderr


def test_a_link_where_a_result_file_should_be_is_replaced_not_followed(lab, reference, tmp_path):
    out = tmp_path / "out" / "tiny"
    shutil.copytree(reference, out)
    target = tmp_path / "someone_elses.csv"
    target.write_text("a,b\n1,2\n")
    (out / "summary" / "free.csv").unlink()
    (out / "summary" / "free.csv").symlink_to(target)
    done = campaign(lab, tmp_path / "out")
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert target.read_text() == "a,b\n1,2\n" and not (out / "summary" / "free.csv").is_symlink()
    assert differences(reference, out) == []


def test_after_a_linked_journal_is_removed_the_campaign_resumes(lab, reference, tmp_path):
    out = tmp_path / "out" / "tiny"
    out.mkdir(parents=True)
    (out / "journal.jsonl").symlink_to(tmp_path / "elsewhere.jsonl")
    one_line(campaign(lab, tmp_path / "out"), EXIT_FILESYSTEM, "journal.jsonl")
    consistent(out)
    (out / "journal.jsonl").unlink()
    assert campaign(lab, tmp_path / "out").returncode == 0
    assert differences(reference, out) == [] and not (tmp_path / "elsewhere.jsonl").exists()


# --- SIGKILL, then --fresh -----------------------------------------------------------------------

@pytest.mark.parametrize("delay_s", [0.0, 0.3])
def test_what_a_killed_session_leaves_is_all_rtahs_s(lab, reference, tmp_path, delay_s):
    """SIGKILL (no cleanup at all) once a run has started, or a little later: everything left in
    the folder is claimed, so ``--fresh`` deletes it and gives the bytes of an untouched run."""
    out = tmp_path / "killed"
    process = subprocess.Popen(command("campaign", "tiny.yaml", "--out", str(out)), cwd=lab, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    journal, deadline = out / "tiny" / "journal.jsonl", time.monotonic() + 120
    while not (journal.is_file() and b'"started"' in journal.read_bytes()) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(delay_s)
    process.kill()
    process.wait(timeout=60)
    listed = campaign(lab, out, "tiny", "--dry-run", "--fresh")
    assert listed.returncode == 0 and "--fresh deletes " in listed.stdout, listed.stderr
    assert campaign(lab, out, "tiny", "--fresh").returncode == 0
    assert differences(reference, out / "tiny") == []


# --- standard output ---------------------------------------------------------------------------

def test_a_closed_stdout_runs_nothing(lab, tmp_path):
    closed = subprocess.run(command("campaign", "tiny.yaml", "--out", str(tmp_path / "out")), cwd=lab, stderr=subprocess.PIPE,
                            text=True, timeout=120, preexec_fn=lambda: os.close(1))
    one_line(closed, EXIT_OUTPUT_CLOSED, OUTPUT_CLOSED)
    assert not (tmp_path / "out").exists()


def test_a_pipe_into_head_stops_the_listing_with_one_line(lab):
    process = subprocess.Popen(command("procedures"), cwd=lab, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline()
    process.stdout.close()  # what head does after its lines
    stderr = process.stderr.read()
    process.wait(timeout=60)
    one_line(subprocess.CompletedProcess(process.args, process.returncode, "", stderr), EXIT_OUTPUT_CLOSED, OUTPUT_CLOSED)


def test_a_campaign_piped_into_head_stops_cleanly_and_resumes_to_the_same_bytes(lab, faulty_reference, tmp_path):
    """The first aborted run's line is read, then the pipe closes: the second one's line cannot be
    written, and the session stops there (or, on a slow reader, at its status table)."""
    out = tmp_path / "out"
    process = subprocess.Popen(command("campaign", "faulty.yaml", "--out", str(out)), cwd=lab, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    first = process.stdout.readline()
    process.stdout.close()
    stderr = process.stderr.read()
    process.wait(timeout=120)
    assert "aborted" in first
    one_line(subprocess.CompletedProcess(process.args, process.returncode, "", stderr), EXIT_OUTPUT_CLOSED, OUTPUT_CLOSED)
    consistent(out / "faulty")
    resumed = campaign(lab, out, "faulty")
    assert resumed.returncode == EXIT_FAILED and "Traceback" not in resumed.stderr, resumed.stderr
    assert differences(faulty_reference, out / "faulty") == []


# --- Ctrl-C while starting up, a corrupt compile cache -------------------------------------------

@pytest.mark.parametrize("after_s", [0.2, 0.5])
def test_ctrl_c_while_starting_up_exits_130_quietly(lab, tmp_path, after_s):
    """Still importing, the command leaves at once and says nothing; checking the campaign, it says
    in one line that nothing was run; once the session has begun (a fast start-up is there by
    0.5 s), it says so in one line (after a newline that ends the terminal's ``^C``) and stops
    after the run in flight. Whichever: 130, one line at most, no traceback."""
    process = subprocess.Popen(command("campaign", "tiny.yaml", "--out", str(tmp_path / "out")), cwd=lab,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == EXIT_INTERRUPTED, (process.returncode, stderr)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr and len(lines) <= 1, stderr


STEP = """\
import numpy as np
from rtahs.control.integrator import cdm_step
x = np.array([1.0, 2.0]); m = np.eye(2) * 0.5; out = np.zeros(2)
cdm_step(x, 0.3 * x, x, 0.002, m, m, m, out, np.zeros(2))
print(out.tolist())
"""


@pytest.mark.parametrize("damage", ["flip", "truncate", "index"])
def test_a_corrupt_compile_cache_file_is_detected_and_rebuilt(tmp_path, damage):
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"} | {"XDG_CACHE_HOME": str(tmp_path / "cache")}

    def step() -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", STEP], capture_output=True, text=True, env=env, timeout=300)

    clean = step()
    assert clean.returncode == 0 and clean.stderr == "", clean.stderr
    (index,) = (tmp_path / "cache").rglob("*.nbi")
    (data,) = (tmp_path / "cache").rglob("*.nbc")
    victim = index if damage == "index" else data
    content = bytearray(victim.read_bytes())
    if damage == "flip":  # one bit in the middle: numba would load it (and crash, or run damaged code)
        content[len(content) // 2] ^= 0x10
    else:
        del content[len(content) // 2:]
    victim.write_bytes(bytes(content))
    rebuilt = step()
    assert rebuilt.returncode == 0 and rebuilt.stdout == clean.stdout, rebuilt.stderr
    one_line(rebuilt, 0, f"rtahs: compiled-code cache file {victim} is corrupt: compiling it again")
    again = step()
    assert again.returncode == 0 and again.stdout == clean.stdout and again.stderr == ""  # rewritten whole


# --- in process: a failed append leaves whole lines, a failed lock write leaves no lock ---------------

def test_a_journal_append_that_fails_halfway_is_cut_back_to_whole_lines(tmp_path, monkeypatch):
    from rtahs.results import journal as journal_module

    with journal_module.Journal(tmp_path) as journal:
        journal.begin(pid=1)
        before = (tmp_path / "journal.jsonl").read_bytes()
        real_write = os.write

        def half_then_full(fd: int, data) -> int:  # the disk fills in the middle of the line
            if fd != journal._fd:
                return real_write(fd, data)
            if len(data) > 10:
                return real_write(fd, bytes(data[:10]))
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(journal_module.os, "write", half_then_full)
        with pytest.raises(OSError, match="No space left"):
            journal.end(outcome="complete")
        monkeypatch.undo()
        assert (tmp_path / "journal.jsonl").read_bytes() == before
        journal.end(outcome="complete")  # the cause is gone: appending goes on
    assert [entry["event"] for entry in journal_module.read_journal(tmp_path / "journal.jsonl")] == ["begin", "end"]


def test_a_lock_whose_write_fails_is_removed(tmp_path, monkeypatch):
    from rtahs.results import lock as lock_module

    real_write = os.write

    def full(fd: int, data) -> int:
        if fd <= 2:
            return real_write(fd, data)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(lock_module.os, "write", full)
    with pytest.raises(OSError, match="No space left"):
        lock_module.CampaignLock(tmp_path).acquire()
    monkeypatch.undo()
    assert not (tmp_path / "lock").exists()  # else the next process would wait for an empty lock to age
    with lock_module.CampaignLock(tmp_path):
        assert (tmp_path / "lock").is_file()


def test_a_compile_cache_on_a_full_disk_costs_a_compilation_not_the_run(tmpfs):
    mount(tmpfs, "size=4k")
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"} | {"XDG_CACHE_HOME": str(tmpfs)}
    expected = subprocess.run([sys.executable, "-c", STEP], capture_output=True, text=True, timeout=300).stdout  # the usual cache
    assert expected.startswith("[")
    for _ in range(2):  # nothing cached: each process compiles, says so once, and computes
        done = subprocess.run([sys.executable, "-c", STEP], capture_output=True, text=True, env=env, timeout=300)
        assert done.stdout == expected
        one_line(done, 0, f"rtahs: cannot write the compiled-code cache in {tmpfs}/", "(No space left on device)")
