"""Writing results: completely or not at all, never over an existing result unless asked, and
never by two runs at once."""

from __future__ import annotations

import contextlib
import contextvars
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

from ..exceptions import InputError

try:  # zlib-ng (a dependency): the same CRC-32 and deflate streams as zlib's, several times quicker
    # (synth.results.npzstream's CRC-32, synth.results.png's deflate); zlib where it is absent
    from zlib_ng import zlib_ng as zlib  # noqa: F401  (used from here by npzstream and png)
except ImportError:  # pragma: no cover -- the package absent (an install with --no-deps)
    import zlib  # noqa: F401


def libc_function(names, argtypes, restype=None):
    """The first of the C library's functions ``names`` that exists, with its ``argtypes`` and
    ``restype`` set (errno kept: ctypes.get_errno), or None: not Linux, no C library to be had
    (a static build), or none of the names (musl has no malloc_trim)."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None
    for name in names:
        f = getattr(libc, name, None)
        if f is not None:
            f.argtypes = argtypes
            f.restype = restype
            return f
    return None


#: the package name every folder the project writes carries in its stamp (run.json's "package")
PACKAGE = "emg-voice-synth"
#: the stamp files by which a folder is known as the project's own: a run folder (``synth run``,
#: ``synth posture``, ``synth compare``: run.json), a sweep (experiment.json), a map (map.json) or
#: a fit (fit_state.json); each a JSON object naming :data:`PACKAGE` (at its top or in its
#: "provenance").  ``--force`` replaces only such a folder (or an empty one).
STAMP_FILES = ("run.json", "experiment.json", "map.json", "fit_state.json")

#: the list, kept in each folder the project writes, of every file it wrote there (JSON, paths
#: relative to the folder): ``--force`` replaces a folder only if everything in it is listed, so a
#: file a user put in a result folder (notes, an area function a run then read) is never deleted.
#: A folder written before the list existed is judged by its stamp alone.
MANIFEST = ".synth-written.json"

#: the files a command reads (its inputs), which its OUT may not hold (see :func:`reading_inputs`)
_INPUTS: contextvars.ContextVar = contextvars.ContextVar("synth_inputs", default=())


@contextlib.contextmanager
def reading_inputs(paths):
    """The files and folders the command inside reads: no OUT replaced under ``--force`` may
    be one of them or hold one (``synth -o data --force`` while data/ holds the recording).
    Scoped to the context (a context variable), so concurrent commands do not share it."""
    paths = tuple(os.path.abspath(p) for p in paths if p is not None and os.path.lexists(p))
    token = _INPUTS.set(_INPUTS.get() + paths)
    try:
        yield
    finally:
        _INPUTS.reset(token)


def _short(name: str, keep: int = 200) -> str:
    """``name`` for the hidden files beside OUT (its lock, its temporary folders): itself, or for a
    name too long to take a prefix and suffix within a file system's 255 bytes, its first
    ``keep`` bytes and a digest of the whole (so two long names never share a lock)."""
    raw = name.encode("utf-8", "surrogateescape")
    if len(raw) <= keep:
        return name
    head = raw[: keep - 17].decode("utf-8", "ignore")
    return f"{head}-{hashlib.sha256(raw).hexdigest()[:16]}"


def placed_path(out) -> Path:
    """Where ``out`` lies: its parent resolved, its own name kept (so a symbolic link OUT is the
    link, never its target)."""
    out = Path(out)
    if out.name in ("", ".", ".."):
        return out.resolve()
    return out.parent.resolve() / out.name


def _json_object(f: Path, max_bytes: int) -> dict | None:
    """The JSON object in the regular file ``f`` (not a link, at most ``max_bytes``), or None."""
    try:
        if f.is_symlink() or not f.is_file() or f.stat().st_size > max_bytes:
            return None
        d = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return d if isinstance(d, dict) else None


def stamped(folder) -> str | None:
    """The stamp file (:data:`STAMP_FILES`) that shows ``folder`` is one the project wrote, or
    None.  Read under a small cap: a stamp is a few kilobytes."""
    for name in STAMP_FILES:
        d = _json_object(Path(folder) / name, 64 * 1024 * 1024)
        if d is None:
            continue
        prov = d.get("provenance")
        if d.get("package") == PACKAGE or (isinstance(prov, dict) and prov.get("package") == PACKAGE):
            return name
        if name == "fit_state.json" and {"digest", "target", "emg", "config"} <= set(d):  # fits before the stamp named the package
            return name
    return None


def _entries(folder: Path) -> list:
    """Every file, link and empty folder under ``folder`` (links not followed), as paths
    relative to it, the manifest itself left out."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = os.path.relpath(root, folder)
        links = [d for d in dirs if os.path.islink(os.path.join(root, d))]
        dirs[:] = [d for d in dirs if d not in links]
        names = files + links
        if not names and not dirs and rel != ".":
            out.append(rel)
        out += [os.path.normpath(os.path.join(rel, n)) for n in names]
    return sorted(e for e in out if e != MANIFEST)


def _manifest(folder: Path) -> set | None:
    d = _json_object(Path(folder) / MANIFEST, 16 * 1024 * 1024)
    if d is None or d.get("package") != PACKAGE or not isinstance(d.get("files"), list):
        return None
    return {x for x in d["files"] if isinstance(x, str)}


def write_manifest(folder, names=None) -> None:
    """Record what the project wrote in ``folder`` (:data:`MANIFEST`): every file now in it
    (``names`` None: a folder that holds only the project's files, e.g. a run's temporary
    folder), or the given ``names``, which it writes or may write (its temporary files too),
    added to those listed before (a folder written in place, e.g. a sweep)."""
    folder = Path(folder)
    files = set(_entries(folder)) if names is None else (_manifest(folder) or set()) | set(names)
    write_json(folder / MANIFEST, {"package": PACKAGE, "files": sorted(files)})


def foreign_entries(folder) -> list | None:
    """The files in ``folder`` that its manifest does not list (None: it has no manifest)."""
    listed = _manifest(Path(folder))
    if listed is None:
        return None
    return [e for e in _entries(Path(folder)) if e not in listed]


def _within(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def check_replaceable(out, *, inputs=(), partial: bool = False) -> None:
    """InputError unless the existing ``out`` is one that ``--force`` may replace: a folder the
    project wrote (:func:`stamped`) or an empty one, not the current folder or one that holds it,
    and holding none of the command's inputs (:func:`reading_inputs` and ``inputs``).  A
    symbolic link is always replaceable: the link is replaced, never what it points to."""
    out = Path(out)
    final = placed_path(out)
    if final.is_symlink():
        return
    what = "partial folder" if partial else "output folder"
    here = os.path.realpath(os.getcwd())
    real = os.path.realpath(final)
    if _within(here, real):
        raise InputError(f"{what} {out} is the current folder or holds it; --force never replaces that: choose another OUT")
    for p in (*_INPUTS.get(), *(os.path.abspath(i) for i in inputs)):
        if _within(os.path.realpath(p), real):
            raise InputError(f"{what} {out} holds an input of this command ({p}); --force never replaces that: "
                             f"choose another OUT")  # fmt: skip
    if not final.is_dir():
        raise InputError(f"{what} {out} is a file, not a folder synth wrote; --force replaces only synth's own "
                         f"folders: remove it yourself or choose another OUT")  # fmt: skip
    _check_own(final, out, what)


def _check_own(folder: Path, out, what: str = "output folder") -> None:
    """InputError unless ``folder`` (a real folder) is empty or the project's own: stamped, and
    holding only what its manifest lists (where it has one)."""
    if not any(folder.iterdir()):
        return
    if stamped(folder) is None:
        raise InputError(f"{what} {out} was not written by synth (it holds none of {', '.join(STAMP_FILES)}); "
                         f"--force replaces only synth's own folders: remove it yourself or choose another OUT")  # fmt: skip
    foreign = foreign_entries(folder)
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise InputError(f"{what} {out} holds files synth did not write ({shown}); --force replaces only what synth "
                         f"wrote: move them out or choose another OUT")  # fmt: skip


def _move_aside(final: Path, out, *, was_link: bool | None = None) -> Path:
    """Move the existing ``final`` into a fresh hidden folder beside it and check, now that it
    can no longer change under us, that it is what ``--force`` may replace (a link, as it was
    when the run started, or the project's own folder); else put it back and refuse.  Returns
    the hidden folder (whose ``previous`` the caller removes once the new result is placed)."""
    old = Path(tempfile.mkdtemp(prefix=f".{_short(final.name)}.old-", dir=final.parent))
    os.rename(final, old / "previous")  # a folder, or a link (moved as a link: rename never follows it)
    moved = old / "previous"
    try:
        if moved.is_symlink():
            if was_link is False:
                raise InputError(f"output folder {out} was replaced by a link while this command ran; nothing was "
                                 f"replaced and the new result was discarded")  # fmt: skip
        elif not moved.is_dir():
            raise InputError(f"output folder {out} is a file, not a folder synth wrote; nothing was replaced")
        else:
            try:
                _check_own(moved, out)
            except InputError as exc:
                raise InputError(f"{exc} (it changed while this command ran; nothing was replaced)") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.rename(moved, final)
        shutil.rmtree(old, ignore_errors=True)
        raise
    return old


def check_output_folder(out: str | os.PathLike, force: bool = False, *, inputs=()) -> Path:
    """Validate an output folder before any work is done.

    An existing non-empty folder, a file or a symbolic link is refused unless ``force``, and
    under ``force`` unless :func:`check_replaceable` allows it; the parent must be creatable and
    writable.
    """
    out = Path(out)
    final = placed_path(out)
    if final.is_symlink():
        if not force:
            raise InputError(f"output folder {out} is a symbolic link; pass --force to replace the link (what it "
                             f"points to is left as it is)")  # fmt: skip
    elif final.exists():
        if not final.is_dir():
            raise InputError(f"output {out}: exists and is not a folder")
        if any(final.iterdir()) and not force:
            raise InputError(f"output folder {out} already exists; pass --force to replace it")
    if force and os.path.lexists(final):
        check_replaceable(out, inputs=inputs)
    parent = final.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output folder {out}: cannot create {parent} ({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"output folder {out}: {parent} is not writable")
    return out


def write_error(out, name: str | None, exc: BaseException) -> InputError:
    """The one-line error for a failed write of file ``name`` of ``out``: ``output folder OUT:
    cannot write NAME (File too large)``; the same for a full disk (ENOSPC), a full quota or any
    other OSError (its strerror), and for a libsndfile error (its own text)."""
    reason = getattr(exc, "strerror", None) or getattr(exc, "error_string", None) or str(exc) or type(exc).__name__
    if name is None:
        name = Path(exc.filename).name if getattr(exc, "filename", None) else "its files"
    return InputError(f"output folder {out}: cannot write {name} ({reason})")


@contextlib.contextmanager
def writing(out, name: str | None = None, errors: tuple = ()):
    """Turn an OSError (or one of ``errors``) raised while writing file ``name`` of the result
    folder ``out`` into :func:`write_error`'s InputError (the cause is kept)."""
    try:
        yield
    except (OSError, *errors) as exc:
        raise write_error(out, name, exc) from exc


def lock_path(out: str | os.PathLike) -> Path:
    """The lock file of output folder ``out``: ``.OUT.lock`` beside it."""
    final = placed_path(out)
    return final.parent / f".{_short(final.name)}.lock"


def _lock_output(out: Path):
    """Take ``out``'s lock (:func:`lock_path`, an flock on it) or refuse with one line naming the
    run that holds it.  The kernel drops an flock when its process ends, however it ends, so the
    file a killed run left behind is simply taken over.  Returns (fd, path), or None where the
    file system has no locks (the run then goes on unlocked)."""
    path = lock_path(out)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP or os.path.islink(path):
                raise InputError(f"output folder {out}: its lock {path} is a symbolic link; remove it (synth never "
                                 f"writes through one)") from None  # fmt: skip
            raise InputError(f"output folder {out}: cannot write in {path.parent} ({exc.strerror})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise InputError(f"output folder {out}: its lock {path} is not a regular file; remove it")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            except OSError:
                text = ""
            os.close(fd)
            pid = text if text.isdigit() else "unknown"
            raise InputError(f"output folder {out} is being written by another run (pid {pid})") from None
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                return None
            raise InputError(f"output folder {out}: cannot lock {path} ({exc.strerror})") from None
        # the run that held the lock removes the file when it lets go: if this is no longer the
        # file at `path`, another run may be locking a new one, so start again with that
        try:
            same = os.path.samestat(os.stat(path), os.fstat(fd))
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    with contextlib.suppress(OSError):  # for the message of a run that finds it held; the lock itself is the flock
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    return fd, path


def _unlock_output(lock) -> None:
    if lock is None:
        return
    fd, path = lock
    with contextlib.suppress(OSError):
        os.unlink(path)  # before letting go, so that no run locks a file that is then removed
    os.close(fd)


@contextlib.contextmanager
def atomic_output_folder(out: str | os.PathLike, force: bool = False, *, inputs=()):
    """Yield a temporary folder beside ``out``; on success rename it to ``out``.

    On any exception (KeyboardInterrupt included) the temporary folder is removed and ``out`` is
    left as it was.  With ``force`` an existing ``out`` is replaced only once the new result is
    complete, and only where :func:`check_replaceable` allows (a symbolic link OUT is replaced as
    a link).  One run at a time: ``out`` is locked (:func:`lock_path`) from start to end, and a
    second run refuses at once.  An OSError from the body for a file inside the temporary folder
    (a full disk, say) becomes an InputError that names ``out`` and the file.
    """
    out = check_output_folder(out, force, inputs=inputs)
    lock = _lock_output(out)
    tmp = old = None
    final = placed_path(out)
    placed = False
    was_link = final.is_symlink() if os.path.lexists(final) else None
    try:
        check_output_folder(out, force, inputs=inputs)  # again: another run may have finished OUT meanwhile
        parent = final.parent
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{_short(final.name)}.partial-", dir=parent))
        except OSError as exc:
            raise InputError(f"output folder {out}: cannot write in {parent} ({exc.strerror})") from None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; a result folder is an ordinary folder
        try:
            yield tmp
        except OSError as exc:
            name = _inside(exc.filename, tmp)
            if name is None:
                raise
            raise write_error(out, name, exc) from exc
        write_manifest(tmp)
        try:
            if os.path.lexists(final):
                if not force:
                    raise InputError(f"output folder {out} was made by someone else while this command ran; pass "
                                     f"--force to replace it (the new result was discarded)")  # fmt: skip
                old = _move_aside(final, out, was_link=was_link)
            os.rename(tmp, final)
            placed = True
        except OSError as exc:
            raise InputError(f"output folder {out}: cannot move the new result into place ({exc.strerror})") from None
    finally:
        if not placed:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            if old is not None and os.path.lexists(old / "previous") and not os.path.lexists(final):
                with contextlib.suppress(OSError):
                    os.rename(old / "previous", final)  # put the earlier result back
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        _unlock_output(lock)


def replace_folder(src, out, *, inputs=()) -> None:
    """Move the finished folder ``src`` to ``out``, replacing what is there only where
    :func:`check_replaceable` allows (a link is replaced as a link); the earlier result is put
    back if the move fails."""
    final = placed_path(out)
    old = None
    write_manifest(src)
    try:
        if os.path.lexists(final):
            check_replaceable(out, inputs=inputs)
            old = _move_aside(final, out)
        try:
            os.rename(src, final)
        except OSError as exc:
            if old is not None and not os.path.lexists(final):
                with contextlib.suppress(OSError):
                    os.rename(old / "previous", final)
            raise InputError(f"output folder {out}: cannot move the new result into place ({exc.strerror})") from None
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def remove_replaceable(out, *, inputs=()) -> None:
    """Remove the existing ``out`` that ``--force`` replaces (a resumable command that builds
    in place, a sweep), after :func:`check_replaceable`: a link is unlinked, never followed."""
    final = placed_path(out)
    if not os.path.lexists(final):
        return
    check_replaceable(out, inputs=inputs)
    shutil.rmtree(_move_aside(final, out), ignore_errors=True)


def _inside(filename, folder: Path) -> str | None:
    """``filename`` relative to ``folder`` (a str), or None if it is not in it."""
    if not filename or not isinstance(filename, (str, os.PathLike)):
        return None
    try:
        return str(Path(os.path.abspath(filename)).relative_to(os.path.abspath(folder)))
    except ValueError:
        return None


def write_csv_table(path: Path, cols, rows: dict) -> None:
    """``rows`` (a dict of row dicts keyed by a sortable id) as CSV at ``path``, in key order,
    through a temporary file renamed into place (a sweep's results.csv, a fit's log)."""
    import csv

    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for k in sorted(rows):
            w.writerow([rows[k].get(c, "") for c in cols])
    os.replace(tmp, path)


def resumable_partial(out: Path, stamp: str, same) -> Path:
    """``OUT.partial``, the folder a resumable command (a map, a fit) builds OUT in: kept if its
    ``stamp`` file (JSON) satisfies ``same(stamp_dict)`` (the same work started again), replaced
    if it is the project's own partial of other work (:func:`stamped`), refused with one line if
    it is anything else (a folder of the user's that happens to have that name, a file, a link),
    and created if missing.  An InputError if it cannot be created."""
    out = Path(out)
    partial = placed_path(out).with_name(placed_path(out).name + ".partial")
    shown = out.with_name(out.name + ".partial")
    if os.path.lexists(partial):  # resume only the same work, replace only our own
        if partial.is_symlink() or not partial.is_dir():
            raise InputError(f"{shown} exists and is not a folder synth wrote; remove or rename it, or choose another OUT")
        try:
            ok = same(json.loads((partial / stamp).read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError, RecursionError):
            ok = False
        if not ok:
            if any(partial.iterdir()) and stamped(partial) is None:
                raise InputError(f"{shown} exists and was not written by synth (no {stamp}); remove or rename it, or "
                                 f"choose another OUT")  # fmt: skip
            check_replaceable(shown, partial=True)
            shutil.rmtree(partial)
    try:
        partial.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output folder {shown}: cannot create ({exc.strerror})") from None
    return partial


def sha256(path) -> str:
    """The SHA-256 of a file, in hex (run.json records it for every input file)."""
    with open(path, "rb") as f:  # in pieces: not the whole file in memory at once
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_json(path: Path, obj) -> None:
    with open(path, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2, sort_keys=False, default=_jsonable)
        f.write("\n")


def _jsonable(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
