"""An ``.npz`` written in place, block by block: every array's final size is known before the
run starts, so the archive is laid out up front (one stored, uncompressed ZIP entry per array)
and each block is written straight to its place with ``os.pwrite``.  Nothing is copied
afterwards and nothing of the run is held in memory.

The file is a standard ZIP64 archive (PKWARE APPNOTE 6.3.x, sections 4.3.7, 4.3.12, 4.3.14-16,
4.5.3): ``numpy.load`` reads it, ``zipfile`` checks its CRCs.  Each entry's local header carries
a ZIP64 extra field with its sizes, and the CRC-32 of every entry is accumulated as the blocks
arrive (in order: blocks must be written in sequence for each array) and patched into the local
headers when the file is closed, before the central directory is written.  Time stamps are fixed
(1980-01-01), so the same arrays give the same bytes.

Every write goes through :func:`_pwrite_all`: ``os.pwrite`` may write fewer bytes than asked (a
disk filling up within the write, a file-size limit, NFS, a signal arriving mid-write), so the
rest is written again until all of it is in or the system says why not (an OSError: ENOSPC,
EFBIG, ...); a write that makes no progress at all is an OSError(ENOSPC).  The arrays' blocks
are reserved on disk when the archive is laid out (:func:`reserve`, Linux), so that a disk too
small for the run fails before the synthesis rather than after it.  A file whose layout fails
is closed and removed.
"""

from __future__ import annotations

import ctypes
import errno
import os
import struct
from pathlib import Path

import numpy as np

from .io import libc_function, zlib

# zlib-ng's CRC-32 folds 16 bytes at a time with carry-less multiplication (PCLMULQDQ /
# VPCLMULQDQ): 10 GB/s here against zlib 1.2's 2-3 GB/s, the largest part of the writer's work
# (0.09 of its 0.25 s for 60 s of signals).  The same CRC-32 (ISO 3309), the same value.
crc32 = zlib.crc32

_DOS_TIME, _DOS_DATE = 0, (0 << 9) | (1 << 5) | 1  # 1980-01-01 00:00:00
_VERSION = 45  # 4.5: ZIP64


def _npy_header(dtype: np.dtype, n: int) -> bytes:
    """The .npy (format 1.0) header of a 1-D C-ordered array of n items, padded to 64 bytes."""
    d = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": (n,)}
    body = repr(d).encode("latin1")
    pad = -(10 + len(body) + 1) % 64  # the magic, version and length (10 bytes), the body, its newline
    body = body + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(body)) + body


#: libc's fallocate(2) (Linux; ``fallocate64`` first, whose offsets are 64-bit on 32-bit systems
#: too), or None.  Not os.posix_fallocate: where the file system cannot reserve blocks, glibc's
#: posix_fallocate writes a byte into every block instead (57,000 writes for 60 s of signals).
_FALLOCATE = libc_function(("fallocate64", "fallocate"),
                            [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64], ctypes.c_int)
#: the answers that mean the disk cannot hold the archive (full, over quota, past a file-size
#: limit): raised.  Any other refusal (no support, a network or FUSE file system's EPERM or EIO)
#: reserves nothing, and the writes go on as they did without a reservation, reporting their own
#: errors.
_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def reserve(fd: int, size: int, path) -> bool:
    """Reserve the first ``size`` bytes of ``fd``'s file on disk (fallocate(2), mode 0: the size
    becomes ``size``, the data reads as zeros).  A disk too full for the whole archive then fails
    here, before the synthesis, with the OSError of the file system (ENOSPC, EDQUOT; EFBIG past a
    file-size limit) naming ``path``, instead of after it; and the blocks' writes find their
    blocks allocated (a quarter less of the writer's pwrite time on ext4).  Returns False, having
    reserved nothing, where the platform or the file system cannot (macOS, some network file
    systems; any refusal but :data:`_NO_ROOM`): the writes then allocate as they go, as before.
    On tmpfs the reservation is memory, taken at the start rather than as the run goes."""
    if _FALLOCATE is None or size <= 0:
        return False
    while True:
        if _FALLOCATE(fd, 0, 0, size) == 0:
            return True
        err = ctypes.get_errno()
        if err != errno.EINTR:  # (a signal during the call: asked again)
            break
    if err in _NO_ROOM:
        raise OSError(err, os.strerror(err), str(path))
    return False


def _pwrite_all(fd: int, data, pos: int, path) -> None:
    """Write all of ``data`` at offset ``pos`` of ``fd``: a short write is continued with the
    remainder; one that writes nothing raises OSError(ENOSPC) naming ``path``."""
    view = memoryview(data).cast("B")
    done = 0
    while done < len(view):
        n = os.pwrite(fd, view[done:], pos + done)
        if n <= 0:
            raise OSError(errno.ENOSPC, f"no space left: the file system took none of the last {len(view) - done} "
                                        f"bytes (at byte {pos + done})", str(path))  # fmt: skip
        done += n


class NpzStream:
    """Lay out ``path`` for arrays ``{name: (dtype, n)}`` and fill them by :meth:`append`."""

    def __init__(self, path, arrays: dict):
        self.path = Path(path)
        self.entries = []  # (name, header offset, data offset, npy header length, total bytes, dtype)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            pos = 0
            for name, (dtype, n) in arrays.items():
                dtype = np.dtype(dtype)
                fname = f"{name}.npy".encode("utf-8")
                hdr = _npy_header(dtype, n)
                size = len(hdr) + n * dtype.itemsize
                local = self._local_header(fname, 0, size)
                _pwrite_all(self.fd, local + hdr, pos, self.path)
                data_pos = pos + len(local) + len(hdr)
                self.entries.append({"name": fname, "offset": pos, "data": data_pos, "size": size, "dtype": dtype,
                                     "n": n, "filled": 0, "crc": crc32(hdr)})  # fmt: skip
                pos = data_pos + n * dtype.itemsize
            reserve(self.fd, pos, self.path)  # a disk too small fails now, not after the run
        except BaseException:  # no descriptor left open, no half-laid-out file left behind
            self.abort()
            self.path.unlink(missing_ok=True)
            raise
        self.end = pos
        self.index = {e["name"].decode()[:-4]: e for e in self.entries}

    @staticmethod
    def _local_header(fname: bytes, crc: int, size: int) -> bytes:
        extra = struct.pack("<HHQQ", 0x0001, 16, size, size)  # ZIP64: uncompressed, compressed size
        return struct.pack("<IHHHHHIIIHH", 0x04034B50, _VERSION, 0x0800, 0, _DOS_TIME, _DOS_DATE, crc,
                           0xFFFFFFFF, 0xFFFFFFFF, len(fname), len(extra)) + fname + extra  # fmt: skip

    def append(self, name: str, x: np.ndarray) -> None:
        """Write the next len(x) items of array ``name`` (converted to its dtype)."""
        e = self.index[name]
        x = np.ascontiguousarray(x, dtype=e["dtype"])
        if e["filled"] + x.size > e["n"]:
            raise ValueError(f"{self.path}: {name} would get more than its {e['n']} items")
        buf = memoryview(x).cast("B")
        _pwrite_all(self.fd, buf, e["data"] + e["filled"] * e["dtype"].itemsize, self.path)
        e["crc"] = crc32(buf, e["crc"])
        e["filled"] += x.size

    def close(self) -> None:
        """Patch the CRCs in, write the central directory and close.  Every array must be full."""
        short = [e["name"].decode() for e in self.entries if e["filled"] != e["n"]]
        if short:
            self.abort()
            raise ValueError(f"{self.path}: arrays not filled: {', '.join(short)}")
        try:
            self._finish()
        finally:
            self.abort()  # (NFS may report a failed write only here: an OSError, the descriptor closed)

    def _finish(self) -> None:
        central = []
        for e in self.entries:
            _pwrite_all(self.fd, struct.pack("<I", e["crc"]), e["offset"] + 14, self.path)
            extra = struct.pack("<HHQQQ", 0x0001, 24, e["size"], e["size"], e["offset"])
            central.append(struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, _VERSION, _VERSION, 0x0800, 0, _DOS_TIME,
                                       _DOS_DATE, e["crc"], 0xFFFFFFFF, 0xFFFFFFFF, len(e["name"]), len(extra), 0,
                                       0, 0, 0, 0xFFFFFFFF) + e["name"] + extra)  # fmt: skip
        cd = b"".join(central)
        cd_pos = self.end
        k = len(self.entries)
        z64_end = struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, _VERSION, _VERSION, 0, 0, k, k, len(cd), cd_pos)
        locator = struct.pack("<IIQI", 0x07064B50, 0, cd_pos + len(cd), 1)
        eocd = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
        _pwrite_all(self.fd, cd + z64_end + locator + eocd, cd_pos, self.path)

    def abort(self) -> None:
        """Close the file (idempotent): after :meth:`close` finished it, or unfinished (the caller removes it)."""
        if self.fd is not None:
            fd, self.fd = self.fd, None
            os.close(fd)
