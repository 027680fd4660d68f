"""Opening an input file safely: a regular file only, read under a size cap.

Every reader of the project (EMG, TextGrid, label files, configurations, area functions,
recordings) opens its file through :func:`open_regular` or :func:`read_capped`, so that a device
(``/dev/zero``), a FIFO, a folder or a file larger than the cap is refused with one line naming
the file before anything is read (docs/reliability.md, "Bounded inputs").  The check is made on
the opened descriptor (``fstat``), not on the name, so a path swapped between check and read
cannot slip a device past it; a FIFO is opened non-blocking, so one with no writer cannot hang
the caller.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ParameterError

#: the default cap of a text input (a configuration, a TextGrid, a label file, an area function)
MAX_TEXT_BYTES = 64 * 1024 * 1024


def _mb(n: int) -> str:
    return f"{n / 1e6:.3g} MB"


def open_regular(path, *, max_bytes: int | None, what: str = "input file", binary: bool = True):
    """``path`` opened for reading (a binary file object) if it is a regular file of at most
    ``max_bytes`` bytes (None: no cap); else ParameterError naming the file."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ParameterError(f"{path}: is a folder; expected the {what} as a file") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ParameterError(f"{path}: is a folder; expected the {what} as a file")
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError(
                f"{path}: not a regular file (a device, a FIFO or a socket); expected the {what} as a regular file"
            )
        if max_bytes is not None and st.st_size > max_bytes:
            raise ParameterError(f"{path}: {_mb(st.st_size)}, over the limit of {_mb(max_bytes)} for the {what}")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb" if binary else "r", closefd=True)


def check_regular(path, *, max_bytes: int | None, what: str = "input file") -> Path:
    """ParameterError unless ``path`` is a regular file of at most ``max_bytes`` bytes; for
    readers (HDF5, libsndfile) that open the file themselves."""
    with open_regular(path, max_bytes=max_bytes, what=what):
        pass
    return Path(path)


def read_capped(path, *, max_bytes: int | None = MAX_TEXT_BYTES, what: str = "input file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes (it may not grow past the cap
    while it is read either)."""
    with open_regular(path, max_bytes=max_bytes, what=what) as f:
        data = f.read() if max_bytes is None else f.read(max_bytes + 1)
    if max_bytes is not None and len(data) > max_bytes:
        raise ParameterError(f"{path}: over the limit of {_mb(max_bytes)} for the {what}")
    return data
