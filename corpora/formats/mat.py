"""MATLAB .mat EMG files, v5 (scipy.io) and v7.3 (HDF5, h5py): read, write, and the checks of a
file cut short or too large, all from the file's bytes.

A MATLAB v5 file is a sequence of elements, each of which declares its size; a v7.3 (HDF5) file
declares its end in its superblock.  A file shorter than it declares is refused.  The variables
are loaded in a child process (corpora._isolated), which is sent the bytes and opens no file.
"""

from __future__ import annotations

import io
import math
import re
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _isolated
from ..emg import EmgRecording, check_size
from ..errors import ParameterError
from .delimited import TIME_COLUMNS, _time_rate, time_unit_s

EXTENSIONS = ("mat",)
RATE_VARIABLES = ("fs", "sr", "sample_rate_hz", "sample_rate", "srate", "rate", "fs_hz")


def _mat_v73(data: bytes) -> bool:
    return b"MATLAB 7.3" in data[:128] or data[:8] == _HDF5_SIGNATURE


def read(data: bytes, path, rate, max_values=None, max_duration_s=None) -> EmgRecording:
    """The recording of a MATLAB v5 or v7.3 file's bytes ``data``, parsed in a child process
    (corpora._isolated: a library that crashes on a file crashes the child) that is sent the bytes."""

    v73 = _mat_v73(data)
    cut = hdf5_cut(data) if v73 else mat5_cut(data)  # the readers would not say so, or not always
    what = "MATLAB v7.3 (HDF5) file" if v73 else "MATLAB file"
    if cut:
        raise ParameterError(f"{path}: not a readable {what}: it is cut short: {cut}")
    variables = _isolated.call(_load_mat73 if v73 else _load_mat5, path, what, data, max_values)
    return _from_mat_variables(variables, path, rate)


def _check_mat_size(path, shapes, limit) -> None:
    """Refuse a MAT file whose numeric variables (``shapes``: their dimensions, from the file's
    headers) hold more than ``limit`` values, before they are loaded (scalars, e.g. fs, are not
    counted); samples are the longest dimension."""
    shapes = [tuple(int(d) for d in s) for s in shapes if math.prod(s) >= 2]
    if limit is None or not shapes:
        return
    values = sum(math.prod(s) for s in shapes)
    samples = max(max(s) for s in shapes)
    columns = sum(math.prod(s) // max(s) for s in shapes)  # a matrix (samples, c) counts c
    check_size(path, samples, columns, None, limit, values=values)


#: variables that may name the channels (a cell array of strings, or a char matrix)
LABEL_VARIABLES = ("channels", "labels", "names")
#: the most cells (or characters) of a MAT variable that is read for its strings, and the most
#: bytes it may take (inflated): channel labels take a few kB; anything larger is not read
MAX_LABEL_CELLS = 65536
MAX_LABEL_BYTES = 4 * 1024 * 1024
#: bytes of a numeric MAT v5 variable beyond its values (tags, flags, dimensions, name)
_MAT5_SLACK = 65536


def _mat5_selection(path, data, variables, max_values) -> list:
    """The names of the variables of a MAT v5 file (``variables``: mat5_variables) that the
    reader reads, each checked from its header before any is read: numeric arrays (their values
    counted against ``max_values``) and small char and cell arrays (channel labels); structs,
    objects, sparse, logical arrays, function handles and larger char or cell arrays are not
    read (a label variable of that kind is refused).  A compressed variable is inflated
    (counted, not kept) and refused if it inflates past what its dimensions hold."""
    chosen, seen = [], set()
    for v in variables:
        if v.name in seen:
            raise ParameterError(f"{path}: variable {v.name!r} appears twice in the file")
        seen.add(v.name)
    # the values read, from the headers: before anything is inflated
    _check_mat_size(path, [v.dims for v in variables if v.mclass in MAT5_NUMERIC], max_values)
    for v in variables:
        n = math.prod(v.dims)
        dims = "x".join(str(d) for d in v.dims)
        label = v.name.lower() in LABEL_VARIABLES
        if v.mclass in MAT5_NUMERIC:
            limit = n * 8 * (2 if v.complex else 1) + _MAT5_SLACK
        elif v.mclass in ("char", "cell") and n <= MAX_LABEL_CELLS:
            limit = MAX_LABEL_BYTES
        else:
            if label:
                raise ParameterError(f"{path}: variable {v.name!r} ({v.mclass} {dims}) cannot hold the channel labels: "
                                     f"expected a cell array of at most {MAX_LABEL_CELLS} strings or a char matrix")  # fmt: skip
            continue  # not used by the reader: not read
        size = inflated_size(data, v, limit) if v.compressed else v.nbytes + 8
        if size > limit:
            if v.mclass in MAT5_NUMERIC:
                raise ParameterError(f"{path}: variable {v.name!r} ({v.mclass} {dims}) inflates to more than {limit} bytes, "
                                     f"more than its {n} values take: refused before it is read (a decompression bomb)")  # fmt: skip
            if label:
                raise ParameterError(f"{path}: variable {v.name!r} ({v.mclass} {dims}) takes more than {limit} bytes "
                                     f"(inflated), too much for channel labels")  # fmt: skip
            continue
        chosen.append(v.name)
    return chosen


def _load_mat5(path, data, max_values=None) -> dict:
    """The variables of a MAT v5 file (runs in a child process: see corpora._isolated): those of
    :func:`_mat5_selection`, checked from their headers before any is read (a v4 file: its
    numeric variables' sizes from scipy.io.whosmat, as it has no compressed variables)."""
    import scipy.io

    try:
        variables = mat5_variables(data)
    except ValueError as exc:
        raise ParameterError(f"{path}: not a readable MATLAB file ({exc})") from None
    names = None if variables is None else _mat5_selection(path, data, variables, max_values)
    if variables is None and max_values is not None:
        try:
            shapes = [s for _n, s, c in scipy.io.whosmat(io.BytesIO(data)) if c in MAT5_NUMERIC]
        except Exception:  # noqa: BLE001 - a damaged file: loadmat below names the problem, as it always did
            shapes = []
        _check_mat_size(path, shapes, max_values)
    raw = scipy.io.loadmat(io.BytesIO(data), squeeze_me=True, chars_as_strings=True, variable_names=names)
    out = {}
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v)
        if a.dtype == object:  # cell arrays: keep what can be a list of strings
            try:
                out[k] = [str(x) for x in np.ravel(a)]
            except Exception:  # noqa: BLE001 - an odd cell array is just not used
                continue
        else:
            out[k] = a
    return out


def _hdf5_refusal(path, name: str, what: str) -> ParameterError:
    return ParameterError(f"{path}: variable {name!r} {what}; refused: the MAT v7.3 reader follows no links and opens "
                          f"nothing outside the file")  # fmt: skip


#: the most links a MAT v7.3 (HDF5) file may hold (its variables, struct fields and cells)
MAX_HDF5_LINKS = 100_000
#: the most chunks of one HDF5 dataset, and the most bytes of one chunk (inflated)
MAX_HDF5_CHUNKS = 1_000_000
MAX_HDF5_CHUNK_BYTES = 64 * 1024 * 1024
_HDF5_FILTERS = {1: "deflate", 2: "shuffle", 3: "fletcher32"}


class _Hdf5Reader:
    """The datasets of an open HDF5 file, read without following anything out of it (issue 35):
    every link in the file must be a hard link (a soft, external or user-defined link is
    refused, wherever it is); a dataset must keep its data in the file (external storage and
    virtual datasets are refused, from their creation properties, before any data are read);
    only the deflate, shuffle and fletcher32 filters are taken, and each compressed chunk is
    inflated (counted, not kept) and refused if it inflates past its size; an object reference
    (a MATLAB cell) must point to a dataset in the file's tree.  As a second wall every dataset
    is opened with a dataset-access property list whose external-file and virtual-dataset
    prefixes are an empty private folder (per open, never the process's environment)."""

    def __init__(self, path, f, empty_dir: str):
        import h5py

        self.path, self.f, self.h5py = path, f, h5py
        self.dapl = h5py.h5p.create(h5py.h5p.DATASET_ACCESS)
        self.dapl.set_efile_prefix(empty_dir.encode())
        self.dapl.set_virtual_prefix(empty_dir.encode())
        self.kinds = {}  # path in the file (str) -> "dataset", "group", "other"
        self._walk()

    def _walk(self) -> None:
        h5l, h5o = self.h5py.h5l, self.h5py.h5o
        links = []

        def visit(name, info):
            links.append((name, info.type))
            return 1 if len(links) > MAX_HDF5_LINKS or info.type != h5l.TYPE_HARD else None

        self.f.id.links.visit(visit, info=True)
        if len(links) > MAX_HDF5_LINKS:
            raise ParameterError(f"{self.path}: more than {MAX_HDF5_LINKS} HDF5 objects; not a MATLAB EMG file")
        names = {h5l.TYPE_SOFT: "is a soft link", h5l.TYPE_EXTERNAL: "is an external link (to another file)"}
        for name, kind in links:
            text = name.decode("utf-8", "replace")
            if kind != h5l.TYPE_HARD:
                raise _hdf5_refusal(self.path, text, names.get(kind, "is a user-defined HDF5 link"))
            t = h5o.get_info(self.f.id, name).type
            self.kinds[text] = {h5o.TYPE_DATASET: "dataset", h5o.TYPE_GROUP: "group"}.get(t, "other")
        for text, kind in self.kinds.items():
            if kind == "dataset":
                self._check(self.open(text), text)

    def open(self, name: str):
        return self.h5py.h5d.open(self.f.id, name.encode(), dapl=self.dapl)

    def _check(self, dsid, name: str) -> None:
        """Refuse a dataset whose data are not in the file, or that takes a filter or a kind of
        reference the reader does not; nothing of its data is read."""
        h5d, h5t = self.h5py.h5d, self.h5py.h5t
        dcpl = dsid.get_create_plist()
        if dcpl.get_layout() == h5d.VIRTUAL:
            raise _hdf5_refusal(self.path, name, "is an HDF5 virtual dataset (its data are in other files)")
        if dcpl.get_external_count() > 0:
            raise _hdf5_refusal(self.path, name, "keeps its data in an external file (HDF5 external storage)")
        filters = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
        for code in filters:
            if code not in _HDF5_FILTERS:
                raise ParameterError(f"{self.path}: variable {name!r} uses HDF5 filter {code}, which this reader does not "
                                     f"take (MATLAB writes deflate)")  # fmt: skip
        tid = dsid.get_type()
        if tid.get_class() == h5t.REFERENCE and not tid.equal(h5t.STD_REF_OBJ):
            raise ParameterError(f"{self.path}: variable {name!r} holds HDF5 region or new-style references, which this "
                                 f"reader does not follow")  # fmt: skip

    def _check_chunks(self, dsid, name: str) -> None:
        """Refuse a dataset whose deflated chunks inflate past their size (each inflated, a
        chunk at a time, counted and dropped), before HDF5's own filter inflates them whole."""
        dcpl = dsid.get_create_plist()
        filters = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
        if dcpl.get_layout() != self.h5py.h5d.CHUNKED or 1 not in filters:
            return
        chunk_bytes = math.prod(dcpl.get_chunk()) * dsid.get_type().get_size()
        if chunk_bytes > MAX_HDF5_CHUNK_BYTES:
            raise ParameterError(f"{self.path}: variable {name!r} has HDF5 chunks of {chunk_bytes} bytes, over the "
                                 f"limit of {MAX_HDF5_CHUNK_BYTES}")  # fmt: skip
        nchunks = dsid.get_num_chunks()
        if nchunks > MAX_HDF5_CHUNKS:
            raise ParameterError(
                f"{self.path}: variable {name!r} has {nchunks} HDF5 chunks, over the limit of {MAX_HDF5_CHUNKS}"
            )
        deflate_bit = 1 << filters.index(1)
        for i in range(nchunks):
            mask, raw = dsid.read_direct_chunk(dsid.get_chunk_info(i).chunk_offset)
            if mask & deflate_bit:  # this chunk was stored without deflate
                continue
            try:
                out = zlib.decompressobj().decompress(raw, chunk_bytes + 5)
            except zlib.error as exc:
                raise ParameterError(
                    f"{self.path}: variable {name!r}: a compressed HDF5 chunk is damaged ({exc})"
                ) from None
            if len(out) > chunk_bytes + 4:  # (fletcher32's checksum may be inside)
                raise ParameterError(f"{self.path}: variable {name!r}: an HDF5 chunk inflates past its {chunk_bytes} bytes: "
                                     f"refused before it is read (a decompression bomb)")  # fmt: skip

    def values(self, name: str):
        """The data of dataset ``name`` (its layout checked when the file was opened, its
        chunks now)."""
        dsid = self.open(name)
        self._check_chunks(dsid, name)
        return self.h5py.Dataset(dsid)[()]

    def dereference(self, ref, name: str) -> str:
        """The name of the dataset an object reference in ``name`` points to: a dataset in the
        file's tree (checked when the file was opened), else refused."""
        h5r, h5i = self.h5py.h5r, self.h5py.h5i
        try:
            obj = h5r.dereference(ref, self.f.id)
            target = (h5i.get_name(obj) or b"").decode("utf-8", "replace").lstrip("/")
        except (KeyError, ValueError, TypeError):
            target = ""
        if self.kinds.get(target) != "dataset":
            raise ParameterError(f"{self.path}: variable {name!r} holds a reference to no dataset of the file's tree; "
                                 f"not followed")  # fmt: skip
        return target

    def attribute(self, name: str, attr: str):
        """A small attribute (at most 64 values) of dataset ``name``, or None."""
        h5a, dsid, key = self.h5py.h5a, self.open(name), attr.encode()
        if not h5a.exists(dsid, key) or h5a.open(dsid, key).get_space().get_simple_extent_npoints() > 64:
            return None
        return self.h5py.Dataset(dsid).attrs.get(attr)


def _load_mat73(path, data, max_values=None) -> dict:
    """The variables of a MAT v7.3 (HDF5) file (runs in a child process: see corpora._isolated):
    its top-level datasets, through :class:`_Hdf5Reader` (nothing outside the file is opened);
    more than ``max_values`` values are refused from the datasets' shapes, and so is a file
    whose datasets to be read take more than 8 bytes a value (as float64) of that limit."""
    import tempfile

    import h5py

    out = {}
    with io.BytesIO(data) as fobj, \
            tempfile.TemporaryDirectory(prefix="corpora-hdf5-empty-") as empty, h5py.File(fobj, "r") as f:  # fmt: skip
        reader = _Hdf5Reader(path, f, empty)
        top = [k for k in f.keys() if reader.kinds.get(k) == "dataset"]  # (keys: the root's links, none followed)
        spaces = {k: reader.open(k) for k in top}
        if max_values is not None:
            _check_mat_size(path, [d.shape for d in spaces.values() if d.dtype.kind in "fiu"], max_values)
            nbytes = sum(d.get_space().get_simple_extent_npoints() * d.get_type().get_size() for d in spaces.values())
            if nbytes > 8 * max_values:
                raise ParameterError(f"{path}: its variables take {nbytes} bytes, over the limit of {8 * max_values} "
                                     f"({max_values} values as float64)")  # fmt: skip
        for k, d in spaces.items():
            cls = reader.attribute(k, "MATLAB_class")
            # a cell array: references to char datasets
            if d.dtype == object and h5py.check_ref_dtype(d.dtype) is not None:
                cells = d.get_space().get_simple_extent_npoints()
                if cells > MAX_LABEL_CELLS:  # (from its dataspace: before a reference is read)
                    raise ParameterError(f"{path}: variable {k!r} has {cells} cells, over the limit of "
                                         f"{MAX_LABEL_CELLS} (a cell array is read only for channel labels)")  # fmt: skip
                targets = [reader.dereference(r, k) for r in np.ravel(reader.values(k))]
                held = sum(reader.open(t).get_space().get_simple_extent_npoints() for t in targets)
                if held > MAX_LABEL_BYTES:  # (from the targets' dataspaces: before one is read)
                    raise ParameterError(f"{path}: variable {k!r}: its cells hold {held} values, over the limit of "
                                         f"{MAX_LABEL_BYTES} for channel labels")  # fmt: skip
                out[k] = ["".join(chr(int(c)) for c in np.ravel(reader.values(t))) for t in targets]
                continue
            a = reader.values(k)
            if cls in (b"char", "char"):
                out[k] = "".join(chr(int(c)) for c in np.ravel(a))
            else:
                out[k] = np.asarray(a).T  # MATLAB stores column-major
    return out


def _from_mat_variables(var: dict, path, rate):
    lower = {k.lower(): k for k in var}
    sr = None
    for name in RATE_VARIABLES:
        if name in lower:
            try:
                sr = float(np.ravel(var[lower[name]])[0])
            except (TypeError, ValueError, IndexError):
                raise ParameterError(f"{path}: variable {lower[name]!r} is not a number") from None
            break
    if sr is not None and rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the file says {sr:g} Hz")
    t, tname, unit = None, None, 1.0
    names = [lower[n] for n in TIME_COLUMNS if n in lower] + [k for k in var if k.lower() not in TIME_COLUMNS]
    for name in names:  # the first time vector: t, t_s, time, time_s, seconds, then time_ms, ...
        u = time_unit_s(name)
        a = var[name]
        if u is not None and isinstance(a, np.ndarray) and a.dtype.kind in "fiu" and a.size >= 2:
            t, tname, unit = np.ravel(np.asarray(a, dtype=np.float64)), name, u
            break
    notes = []
    if t is not None:
        tsr = _time_rate(t, path, "sample", 0, unit).sr_Hz
        if sr is not None and abs(tsr - sr) > 1e-3 * sr:
            raise ParameterError(f"{path}: the time vector {tname!r} says {tsr:g} Hz but {sr:g} Hz is stated")
        if sr is None:  # (a stated rate is the rate: the time vector's is an estimate)
            sr = tsr
        if unit != 1.0:
            uname = {1e-3: "ms", 1e-6: "us"}.get(unit, f"{unit:g} s")
            notes.append(f"time vector {tname!r} in {uname}")
        t = t * unit
    t0 = float(t[0]) if t is not None else 0.0
    sr = rate if sr is None else sr
    if sr is None:
        raise ParameterError(f"{path}: no sample rate: add a variable fs (Hz) or a time vector t, or give --emg-rate")
    skip = {lower.get(n) for n in RATE_VARIABLES} | {tname, None}
    for k in var:
        if k != tname and time_unit_s(k) is not None:
            skip.add(k)
            if np.asarray(var[k]).dtype.kind in "fiu" and np.asarray(var[k]).size >= 2:
                notes.append(f"variable {k!r}: a second time vector, not a channel; ignored")
    # a matrix with channel labels ...
    for mname in ("emg", "data"):
        if mname in lower:
            m = np.asarray(var[lower[mname]], dtype=np.float64)
            if m.ndim == 1:
                m = m[:, None]
            if m.shape[0] < m.shape[1]:
                m = m.T
            labels = [f"channel {i + 1}" for i in range(m.shape[1])]
            named = [lower[n] for n in LABEL_VARIABLES if n in lower]  # the last of them names the columns
            if named:
                labels = [str(x).strip() for x in np.ravel(var[named[-1]])]
            if len(labels) != m.shape[1]:
                raise ParameterError(f"{path}: {m.shape[1]} EMG columns but {len(labels)} channel labels")
            return EmgRecording(m, tuple(labels), float(sr), t0, str(path), notes=tuple(notes))
    # ... or one vector per channel
    chans, cols = [], []
    for k, v in var.items():
        if k in skip or k.lower() in LABEL_VARIABLES:
            continue
        a = np.asarray(v)
        if a.dtype.kind not in "fiu" or a.size < 2:
            continue
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1:
            raise ParameterError(f"{path}: variable {k!r} has shape {a.shape}; expected one vector per channel")
        chans.append(k)
        cols.append(a.astype(np.float64))
    if not cols:
        raise ParameterError(f"{path}: no EMG channels (vectors named after the muscles, or a matrix 'emg')")
    n = {c.size for c in cols}
    if len(n) != 1:
        raise ParameterError(f"{path}: channels have different lengths {sorted(n)}")
    if t is not None and t.size != cols[0].size:
        raise ParameterError(f"{path}: time vector has {t.size} samples, channels {cols[0].size}")
    return EmgRecording(np.stack(cols, axis=1), tuple(chans), float(sr), t0, str(path), notes=tuple(notes))


def _matname(c: str) -> str:
    n = re.sub(r"\W", "_", c)
    return n if n[:1].isalpha() else f"ch_{n}"


def _write_mat73(path: Path, variables: dict) -> None:
    """A MATLAB 7.3 file: HDF5 behind a 512-byte MATLAB header, each of ``variables`` (name:
    vector or number) a double row."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        for name, v in variables.items():
            f.create_dataset(name, data=np.atleast_2d(v)).attrs["MATLAB_class"] = np.bytes_("double")
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Jan  1 00:00:00 1970 HDF5 schema 1.00 ."
    head = head.ljust(116) + b"\x00" * 8 + b"\x00\x02IM"
    with open(path, "r+b") as f:
        f.write(head.ljust(512, b"\x00"))


def _mat5_byte_order(head: bytes) -> str | None:
    """The struct byte order ("<" or ">") a MATLAB v5 file's 128-byte header declares by its
    endian indicator (b"IM" little-endian, b"MI" big-endian), or None for no v5 header."""
    return {b"IM": "<", b"MI": ">"}.get(head[126:128]) if len(head) >= 128 else None


def mat5_cut(data: bytes) -> str | None:
    """What is missing from a MATLAB v5 file cut short (a variable whose element runs past the
    end of the file), or None."""
    end = _mat5_byte_order(data[:128])
    if end is None:
        return None
    pos = 128
    for k in range(1, 1_000_000):
        if pos >= len(data):
            return None
        tag = data[pos : pos + 8]
        if len(tag) < 8:
            return f"variable {k} (at byte {pos}) is cut {len(tag)} bytes into its 8-byte tag"
        mdtype, nbytes = struct.unpack(end + "II", tag)
        if mdtype >> 16 or nbytes == 0:  # not a variable's element: the MAT reader reports it
            return None
        have = len(data) - pos - 8
        if nbytes > have:
            name = _mat5_name(tag, data[pos + 8 : pos + 8 + min(have, 4096)], end, mdtype)
            what = f"variable {k}" + (f" ({name!r})" if name else "")
            return f"{what} at byte {pos} declares {nbytes} bytes, {have} are present"
        pos += 8 + nbytes
    return None


def _mat5_name(tag: bytes, body: bytes, end: str, mdtype: int) -> str | None:
    """The name of a (perhaps compressed: ``mdtype`` 15) miMATRIX element from its ``tag`` and
    first bytes ``body``, if they hold it (:func:`_mat5_header`)."""
    try:
        head = zlib.decompressobj().decompress(body, 4096) if mdtype == 15 else tag + body
        name = _mat5_header(head, end)[3]
    except (ValueError, struct.error, zlib.error):
        return None
    return name if name.isprintable() else None


#: MATLAB v5 array classes (the class byte of an miMATRIX element's array flags)
MAT5_CLASSES = {1: "cell", 2: "struct", 3: "object", 4: "char", 5: "sparse", 6: "double", 7: "single", 8: "int8",
                9: "uint8", 10: "int16", 11: "uint16", 12: "int32", 13: "uint32", 14: "int64", 15: "uint64",
                16: "function_handle", 17: "opaque"}  # fmt: skip
#: the numeric classes (their values counted against MAX_EMG_VALUES)
MAT5_NUMERIC = ("double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64")
#: bytes of a variable's start read (inflated, for a compressed one) to find its class, dimensions and name
_MAT5_HEAD_BYTES = 1 << 16
_INFLATE_PIECE = 1 << 20


@dataclass(frozen=True)
class Mat5Variable:
    """A top-level variable of a MATLAB v5 file, from its header only: ``mclass`` (MAT5_CLASSES'
    name, "logical" for a logical array, "unknown" otherwise), ``dims``, ``complex``, and where its
    element is (``offset`` of its tag, ``nbytes`` as declared, ``compressed``)."""

    index: int
    name: str
    mclass: str
    dims: tuple
    complex: bool
    offset: int
    nbytes: int
    compressed: bool


def _mat5_element(buf: bytes, pos: int, end: str):
    """(type, data, next position) of the data element at ``pos`` of ``buf`` (small data element
    format too); ValueError if it does not fit."""
    if pos + 8 > len(buf):
        raise ValueError("the header is cut")
    t, n = struct.unpack(end + "II", buf[pos : pos + 8])
    if t >> 16:  # small data element: size in the upper half of the first word, data in the second
        n, t = t >> 16, t & 0xFFFF
        if n > 4:
            raise ValueError("a small data element of more than 4 bytes")
        return t, buf[pos + 4 : pos + 4 + n], pos + 8
    if pos + 8 + n > len(buf):
        raise ValueError(f"a header element of {n} bytes")
    return t, buf[pos + 8 : pos + 8 + n], pos + 8 + n + (-n % 8)


def _mat5_header(head: bytes, end: str):
    """(class, dims, complex, name) of a miMATRIX element's first bytes ``head`` (its tag first)."""
    mdtype, _n = struct.unpack(end + "II", head[:8])
    if mdtype != 14:
        raise ValueError(f"element type {mdtype}, not a MATLAB array (14)")
    t, flags, pos = _mat5_element(head, 8, end)
    if len(flags) < 4:
        raise ValueError("no array flags")
    word = struct.unpack(end + "I", flags[:4])[0]
    cls = MAT5_CLASSES.get(word & 0xFF, "unknown")
    if word & 0x200 and cls in MAT5_NUMERIC:
        cls = "logical"
    t, dims, pos = _mat5_element(head, pos, end)
    if t != 5 or len(dims) % 4:
        raise ValueError("no dimensions")
    dims = struct.unpack(end + f"{len(dims) // 4}i", dims)
    if any(d < 0 for d in dims):
        raise ValueError(f"negative dimensions {dims}")
    t, raw, pos = _mat5_element(head, pos, end)
    return cls, tuple(dims), bool(word & 0x800), raw.decode("latin-1")


def mat5_variables(data: bytes, *, max_variables: int = 100_000) -> list | None:
    """The top-level variables of a MATLAB v5 file (:class:`Mat5Variable`), read from their
    headers only: a compressed one is inflated no further than its first 64 KiB.  None if the
    file is not a v5 file (a v4 file; the MAT reader then reports what it finds); ValueError,
    naming the variable, if a header cannot be made out."""
    end = _mat5_byte_order(data[:128])
    if end is None:
        return None
    out, pos = [], 128
    while pos + 8 <= len(data):
        if len(out) >= max_variables:
            raise ValueError(f"more than {max_variables} variables")
        tag = data[pos : pos + 8]
        mdtype, nbytes = struct.unpack(end + "II", tag)
        if mdtype == 0 and nbytes == 0:  # zero padding after the last variable: the MAT reader decides
            break
        k = len(out) + 1
        if mdtype == 15:  # miCOMPRESSED: inflate the start only, 64 KiB of it at a time
            d, body, stop = zlib.decompressobj(), b"", min(pos + 8 + nbytes, len(data))
            for at in range(pos + 8, stop, 1 << 16):
                if len(body) >= _MAT5_HEAD_BYTES or d.eof:
                    break
                try:
                    body += d.decompress(data[at : min(at + (1 << 16), stop)], _MAT5_HEAD_BYTES - len(body))
                except zlib.error as exc:
                    raise ValueError(f"variable {k} (at byte {pos}): its compressed data are damaged ({exc})") from None
                if d.unconsumed_tail:
                    break  # (the first 64 KiB are out)
        elif mdtype == 14:
            body = tag + data[pos + 8 : pos + 8 + min(nbytes, _MAT5_HEAD_BYTES)]
        else:
            raise ValueError(f"variable {k} (at byte {pos}): element type {mdtype}, not a MATLAB array")
        try:
            cls, dims, cplx, name = _mat5_header(body, end)
        except (ValueError, struct.error) as exc:
            raise ValueError(f"variable {k} (at byte {pos}): {exc}") from None
        out.append(Mat5Variable(k, name, cls, dims, cplx, pos, nbytes, mdtype == 15))
        pos += 8 + nbytes
    return out


def inflated_size(data: bytes, var: Mat5Variable, limit: int) -> int:
    """The bytes a compressed variable inflates to, counted as it is inflated, a piece at a time
    (never held), up to ``limit`` (limit + 1: more than that)."""
    total, d = 0, zlib.decompressobj()
    stop = min(var.offset + 8 + var.nbytes, len(data))
    for at in range(var.offset + 8, stop, _INFLATE_PIECE):
        piece = data[at : min(at + _INFLATE_PIECE, stop)]
        while piece and not d.eof:
            total += len(d.decompress(piece, _INFLATE_PIECE))
            if total > limit:
                return limit + 1
            piece = d.unconsumed_tail
        if d.eof:
            break
    return total


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def hdf5_cut(data: bytes) -> str | None:
    """What is missing from an HDF5 file (a MATLAB v7.3 file) shorter than its superblock
    declares, or None."""
    size, off = len(data), 0
    while data[off : off + 8] != _HDF5_SIGNATURE:  # the superblock is at 0, 512, 1024, 2048, ...
        if off + 8 > size:
            return None
        off = 512 if off == 0 else 2 * off
    sb = data[off + 8 : off + 104]
    if not sb:
        return None
    version = sb[0]
    if version in (0, 1):  # at `at`: the base, free-space and end-of-file addresses
        width, at = (sb[5] if len(sb) > 5 else 0), (16 if version == 0 else 20)
    elif version in (2, 3):  # at `at`: the base, superblock extension and end-of-file addresses
        width, at = (sb[1] if len(sb) > 1 else 0), 4
    else:
        return None
    if width not in (2, 4, 8) or len(sb) < at + 3 * width:
        return None
    base, eof = (int.from_bytes(sb[at + i * width : at + (i + 1) * width], "little") for i in (0, 2))
    undefined = (1 << (8 * width)) - 1
    if eof == undefined or base == undefined:
        return None
    declared = eof + off - base  # as the HDF5 library reads it (a base other than the superblock's is moved to it)
    if declared <= size:
        return None
    return f"its HDF5 superblock declares {declared} bytes, {size} are present"


def write_recording(path: Path, rec: EmgRecording) -> None:
    """One vector per channel plus fs: MATLAB v5 (scipy.io), or v7.3 for a name ``*.v73.mat``."""
    variables = {**{_matname(c): rec.data[:, j] for j, c in enumerate(rec.channels)}, "fs": rec.sr_Hz}
    if path.name.lower().endswith(".v73.mat"):
        return _write_mat73(path, variables)
    import scipy.io

    scipy.io.savemat(str(path), variables)
