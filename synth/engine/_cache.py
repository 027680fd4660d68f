"""Keep numba's on-disk cache honest for kernels that call kernels in other files.

numba checks a cached function against the modification stamp of *its own* source file only, so
the coupled loop (``synth.engine.kernels.run_block``, compiled per vocal-fold model) would keep
running stale machine code after an edit (or an upgrade) of the model's source or of
``tract/kernels.py``.  :func:`guard` records a hash of those dependency sources beside the cache
and empties the cache index when the hash changes.  The stamp is named by the function's
qualified name, which each model's copy has of its own (synth.engine.folds.kernel_for), so two
models never flush each other's caches.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def guard(dispatcher, dependency_files) -> None:
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(cache, "_cache_path", None)
    if not path:
        return
    stamp = Path(path) / f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}.deps"
    digest = hashlib.sha256(b"".join(Path(p).read_bytes() for p in dependency_files)).hexdigest()
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        cache.flush()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only cache location: numba then recompiles or uses what it has
        pass
