"""rtahs: real-time aeroelastic hybrid simulation of bridge-deck section models.

Importing the package sets up four things before anything else of rtahs is imported:

* numba's compile cache: a directory keyed by the source of every module that compiles code, and
  every cache file sealed with the sha256 of its contents (``_SealedCacheFile``), so that a
  corrupted file (truncated, edited, bit rot) is detected, compiled again and rewritten instead
  of crashing the process or running wrong machine code;
* Arrow's memory pool: the C heap (``ARROW_DEFAULT_MEMORY_POOL=system`` unless set), which gives
  freed buffers back, so that a long run's memory does not grow with its length;
* glibc's malloc with a fixed mmap threshold (``_large_blocks_mapped_alone``), for the same reason;
* for the ``rtahs`` command line only: a Ctrl-C while it is still importing exits 130 without a
  traceback and without running anything (``rtahs.cli.main`` restores Python's own handler when
  the command starts). The handler leaves at once rather than raise ``KeyboardInterrupt``: a
  library's bare ``except:`` during its import could swallow the exception, and the command
  would then run to its end as if nobody had pressed Ctrl-C (seen: exit 0 after a Ctrl-C 0.2 s
  into start-up).
"""

import ctypes
import hashlib
import os
import pickle
import signal
import sys
from pathlib import Path
from types import TracebackType
from typing import Any

from rtahs.exits import EXIT_INTERRUPTED


def _numba_cache_dir() -> Path:
    """A compiled-code cache keyed by the package's source.

    numba's ``cache=True`` invalidates a function's cache only when its own file changes, not
    when a compiled function it calls (in another module) does: a stale kernel would run silently.
    Keying the cache directory by a hash of every module that compiles code (this one included:
    it defines the cache's file format) makes any change to them recompile everything.
    """
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        source = path.read_bytes()
        if b"import numba" in source:
            digest.update(path.relative_to(package).as_posix().encode())
            digest.update(source)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "rtahs" / "numba" / digest.hexdigest()[:16]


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
    """glibc's malloc: every block of 128 KiB or more in a mapping of its own, given back when freed.

    By default glibc raises that threshold each time such a block is freed (up to 32 MiB), after
    which big arrays come from the heap, where ``calloc`` must clear them (``np.zeros`` of a plan's
    per-tick arrays becomes resident at once) and freed memory stays resident: a 3600 s run then
    peaks ~30 MB higher than its data. Fixing the threshold (``mallopt(M_MMAP_THRESHOLD)``) turns
    the adjustment off. Where there is no glibc (``mallopt`` missing), nothing changes.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(_M_MMAP_THRESHOLD, 128 * 1024)


_M_MMAP_THRESHOLD = -3  # <malloc.h>
_large_blocks_mapped_alone()

import numba.core.caching  # noqa: E402  (numba reads NUMBA_CACHE_DIR when it is imported)

SEAL = b"rtahs-sha256\n"
_SEAL_LENGTH = len(SEAL) + hashlib.sha256().digest_size
_CORRUPT: set[str] = set()  # the cache files found corrupt in this process
_UNWRITABLE: set[str] = set()  # the cache folders this process could not write to


def _unseal(data: bytes, path: str) -> bytes | None:
    """The payload of a sealed cache file, or None (and one line on stderr) when it does not match its seal."""
    payload = data[_SEAL_LENGTH:]
    if data[:len(SEAL)] == SEAL and data[len(SEAL):_SEAL_LENGTH] == hashlib.sha256(payload).digest():
        return payload
    _corrupt(path)
    return None


def _corrupt(path: str) -> None:
    """Say once per process that the cache file ``path`` is corrupt (numba reads an index twice: to load, then to save)."""
    if path not in _CORRUPT:
        _CORRUPT.add(path)
        stderr_line(f"rtahs: compiled-code cache file {path} is corrupt: compiling it again")


def stderr_line(line: str) -> None:
    """One line on stderr, unbuffered (numba may be called from a forked worker), if stderr can take it."""
    try:
        os.write(2, (line + "\n").encode(errors="replace"))
    except OSError:
        pass


class _SealedCacheFile(numba.core.caching.IndexDataCacheFile):
    """numba's index and data files with a seal (``SEAL`` and the payload's sha256) before the payload.

    A file whose seal does not match is a cache miss: numba compiles the function again and
    overwrites the file (numba itself would raise from ``pickle``, abort in LLVM or run damaged
    code). The index is numba's format (its version, pickled, then the payload) with the payload
    sealed; the loaders repeat numba's own checks (version, source stamp).
    """

    def save(self, key: Any, data: Any) -> None:
        """numba's ``save``; a cache that cannot be written (a full or read-only disk) costs a
        compilation next time, not this process: one line on stderr, and on."""
        try:
            super().save(key, data)
        except OSError as error:
            if self._cache_path not in _UNWRITABLE:
                _UNWRITABLE.add(self._cache_path)
                stderr_line(f"rtahs: cannot write the compiled-code cache in {self._cache_path} ({error.strerror or error}): "
                      "it is compiled again next time")

    def _dump(self, obj: Any) -> bytes:
        payload = super()._dump(obj)
        return SEAL + hashlib.sha256(payload).digest() + payload

    def _load_index(self) -> dict[Any, str]:
        try:
            with open(self._index_path, "rb") as file:
                version = pickle.load(file)
                data = file.read()
        except FileNotFoundError:
            return {}
        except Exception:  # noqa: BLE001 -- whatever pickle raises on damaged bytes: the version before the seal is corrupt
            _corrupt(self._index_path)
            return {}
        if version != self._version:
            return {}
        payload = _unseal(data, self._index_path)
        if payload is None:
            return {}
        stamp, overloads = pickle.loads(payload)
        return overloads if stamp == self._source_stamp else {}

    def _load_data(self, name: str) -> Any:
        path = self._data_path(name)
        with open(path, "rb") as file:
            payload = _unseal(file.read(), path)
        if payload is None:
            raise FileNotFoundError(path)  # what numba's ``load`` takes for a miss
        return pickle.loads(payload)


numba.core.caching.IndexDataCacheFile = _SealedCacheFile  # type: ignore[misc]  (read when a function's cache is made)
