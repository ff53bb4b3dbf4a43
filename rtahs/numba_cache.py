"""numba's compile cache with a seal on every file, so a damaged file is a cache miss, not a crash.

numba does not check its cache files (numba issue #10434): a truncated one raises from
``pickle``, a flipped bit can abort the process inside LLVM or load damaged machine code.
``seal(numba.core.caching)`` replaces numba's ``IndexDataCacheFile`` (read by each function's
cache when it is made) with a subclass whose index and data files carry ``SEAL`` and the sha256
of their payload; a file that does not match is a cache miss, reported in one line on stderr,
compiled again and rewritten. ``rtahs/__init__.py`` calls ``seal`` when numba's caching module is
imported. The subclass overrides numba's private ``_dump``, ``_load_index`` and ``_load_data`` (as
in numba 0.68): a numba that changes them fails ``tests/campaign/test_filesystem.py``.
"""

from __future__ import annotations

import hashlib
import pickle
from types import ModuleType
from typing import Any

from rtahs import stderr_line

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


def sealed_cache_file(base: type) -> type:
    """numba's ``IndexDataCacheFile`` (``base``) with a seal (``SEAL`` and the payload's sha256) before the payload.

    A file whose seal does not match is a cache miss: numba compiles the function again and
    overwrites the file (numba itself would raise from ``pickle``, abort in LLVM or run damaged
    code). The index is numba's format (its version, pickled, then the payload) with the payload
    sealed; the loaders repeat numba's own checks (version, source stamp).
    """

    class SealedCacheFile(base):  # type: ignore[valid-type, misc]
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

    return SealedCacheFile


def seal(caching: ModuleType) -> None:
    """Put the seal on numba's caching module ``caching`` (``numba.core.caching``), once."""
    if not getattr(caching.IndexDataCacheFile, "rtahs_sealed", False):
        sealed = sealed_cache_file(caching.IndexDataCacheFile)
        sealed.rtahs_sealed = True
        caching.IndexDataCacheFile = sealed
