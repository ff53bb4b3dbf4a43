"""rtahs: real-time aeroelastic hybrid simulation of bridge-deck section models."""

import hashlib
import os
from pathlib import Path


def _numba_cache_dir() -> Path:
    """A compiled-code cache keyed by the package's source.

    numba's ``cache=True`` invalidates a function's cache only when its own file changes, not
    when a compiled function it calls (in another module) does: a stale kernel would run silently.
    Keying the cache directory by a hash of every module that compiles code makes any change to
    them recompile everything.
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


os.environ.setdefault("NUMBA_CACHE_DIR", str(_numba_cache_dir()))
