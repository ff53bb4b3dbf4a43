"""rtahs: real-time aeroelastic hybrid simulation of bridge-deck section models.

Importing the package sets up four things before anything else of rtahs is imported, and
imports nothing heavy itself (no numba: the command line's help and ``validate`` start at once):

* numba's compile cache: a directory keyed by the source of every module that compiles code, and
  every cache file sealed with the sha256 of its contents (``rtahs.numba_cache``), so that a
  corrupted file (truncated, edited, bit rot) is detected, compiled again and rewritten instead
  of crashing the process or running wrong machine code. The seal is put on numba when
  ``numba.core.caching`` is first imported (``_SealOnImport``), whoever imports it;
* Arrow's memory pool: the C heap (``ARROW_DEFAULT_MEMORY_POOL=system`` unless set), which gives
  freed buffers back, so that a long run's memory does not grow with its length;
* glibc's malloc with a fixed mmap threshold of 4 MiB (``_large_blocks_mapped_alone``), for the same
  reason;
* for the ``rtahs`` command line only: a Ctrl-C while it is still importing exits 130 without a
  traceback and without running anything (``rtahs.cli.main`` restores Python's own handler when
  the command starts). The handler leaves at once rather than raise ``KeyboardInterrupt``: a
  library's bare ``except:`` during its import could swallow the exception, and the command
  would then run to its end as if nobody had pressed Ctrl-C (seen: exit 0 after a Ctrl-C 0.2 s
  into start-up).
"""

import ctypes
import hashlib
import importlib.abc
import importlib.machinery
import os
import signal
import sys
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Any

from rtahs.exits import EXIT_INTERRUPTED

CACHE_FORMAT = "numba_cache.py"  # the module that defines the cache files' format (their seal)


def stderr_line(line: str) -> None:
    """One line on stderr, unbuffered (numba may be called from a forked worker), if stderr can take it."""
    try:
        os.write(2, (line + "\n").encode(errors="replace"))
    except OSError:
        pass


def _numba_cache_dir() -> Path:
    """A compiled-code cache keyed by the package's source.

    numba's ``cache=True`` invalidates a function's cache only when its own file changes, not
    when a compiled function it calls (in another module) does: a stale kernel would run silently.
    Keying the cache directory by a hash of every module that compiles code (and of
    ``CACHE_FORMAT``, which defines the cache's file format) makes any change to them recompile
    everything.
    """
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        source = path.read_bytes()
        if b"import numba" in source or path.relative_to(package).as_posix() == CACHE_FORMAT:
            digest.update(path.relative_to(package).as_posix().encode())
            digest.update(source)
    return cache_home() / "numba" / digest.hexdigest()[:16]


def cache_home() -> Path:
    """rtahs's caches of derived data (compiled code, parsed sources): ``$XDG_CACHE_HOME/rtahs``,
    by default ``~/.cache/rtahs``. Deleting it costs time, never results."""
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "rtahs"


def _is_command_line() -> bool:
    """Whether this process is the ``rtahs`` command (the console script or ``python -m rtahs.cli``)."""
    if Path(sys.argv[0]).name == "rtahs":
        return True
    argv = getattr(sys, "orig_argv", [])
    return any(flag == "-m" and module == "rtahs.cli" for flag, module in zip(argv, argv[1:]))


def _quiet_interrupt(kind: type[BaseException], value: BaseException, traceback: TracebackType | None) -> None:
    """``sys.excepthook`` of the command line: an uncaught Ctrl-C exits 130 without a traceback."""
    if issubclass(kind, KeyboardInterrupt):
        os._exit(EXIT_INTERRUPTED)
    sys.__excepthook__(kind, value, traceback)


def _leave_at_start_up(signum: int, frame: object) -> None:
    """SIGINT handler while the command line imports (``rtahs.cli.main`` replaces it): exit 130 now."""
    os._exit(EXIT_INTERRUPTED)


if _is_command_line():
    sys.excepthook = _quiet_interrupt
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where the shell made it ignored
        signal.signal(signal.SIGINT, _leave_at_start_up)

os.environ.setdefault("NUMBA_CACHE_DIR", str(_numba_cache_dir()))
# Arrow's buffers from the C heap (read when pyarrow is imported): the default mimalloc pool keeps
# the pages of a run's streamed chunks and of a column's row groups once freed, ~30 MB more at the
# peak of a 3600 s run (rtahs.memory); the bytes written are the same with either pool.
os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")


def _large_blocks_mapped_alone() -> None:
    """glibc's malloc: every block of ``MAPPED_ALONE_BYTES`` (4 MiB) or more in a mapping of its own,
    given back when freed.

    By default glibc raises that threshold each time such a block is freed (up to 32 MiB), after
    which big arrays come from the heap, where ``calloc`` must clear them (``np.zeros`` of a plan's
    per-tick arrays becomes resident at once) and freed memory stays resident: a 3600 s run then
    peaks ~30 MB higher than its data. Fixing the threshold (``mallopt(M_MMAP_THRESHOLD)``) turns
    the adjustment off. At glibc's initial 128 KiB, every block the runs make and free again (a
    chunk of the record, 360 KB; its float32 copy; an analysis's FFT, 1-2 MB; a Parquet file's
    buffers) was a fresh mapping whose pages fault in one by one: 4 ms of a 30 ms run. At 4 MiB
    they are reused from the heap (a 60 s free-vibration run 30.5 -> 26.6 ms), while a long run's
    per-tick arrays (14 MB and up at 3600 s) are still mapped alone: the 3600 s runs peak 1-13 MB
    higher (free vibration 364 MB against 351 MB; ratio to a 60 s run 1.08, sine sweep 1.14).
    Where there is no glibc (``mallopt`` missing), nothing changes.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(_M_MMAP_THRESHOLD, MAPPED_ALONE_BYTES)


MAPPED_ALONE_BYTES = 4 << 20
_M_MMAP_THRESHOLD = -3  # <malloc.h>
_large_blocks_mapped_alone()


class _SealOnImport(importlib.abc.MetaPathFinder):
    """Seals numba's cache (``rtahs.numba_cache.seal``) the moment ``numba.core.caching`` is imported.

    Importing rtahs imports no numba (``rtahs --help`` or ``rtahs validate`` need none): whichever
    module first compiles code imports numba, and with it ``numba.core.caching``, whose loader
    this finder wraps, so the seal is in place before any function's cache exists.
    """

    def find_spec(self, name: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if name != NUMBA_CACHING:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _SealingLoader(spec.loader)
        return spec


class _SealingLoader(importlib.abc.Loader):
    """numba's own loader of ``numba.core.caching``, then the seal on the module it made."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self.loader.exec_module(module)
        from rtahs.numba_cache import seal

        seal(module)


NUMBA_CACHING = "numba.core.caching"
if NUMBA_CACHING in sys.modules:  # numba was imported before rtahs (a notebook, a test runner's plugin)
    from rtahs.numba_cache import seal

    seal(sys.modules[NUMBA_CACHING])
else:
    sys.meta_path.insert(0, _SealOnImport())
