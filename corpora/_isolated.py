"""Run a third-party file parser in a child process, so that a crash in its C code on a
malformed file becomes an error message instead of killing the caller (scipy's MAT-file reader
segfaults on some corrupted .mat files, found by tests/test_properties.py; HDF5 can too).

The child is a fresh interpreter (``python -I -c BOOT``, by :mod:`subprocess`), not a
:mod:`multiprocessing` child: a daemonic process (every Dask worker is one) may start a
subprocess but no multiprocessing child (issue 36); a "spawn" child would import the caller's
``__main__`` file again (a script without the ``if __name__ == "__main__":`` guard would run
twice); and a child that is never forked cannot inherit a lock held by the caller's threads.

The request (the caller's import path, then the reader, a module-level function pickled by its
name, with the file and its arguments) goes to the child's stdin; the answer (plain numpy
arrays, or the reader's one-line error) comes back pickled on a descriptor of its own; whatever
the C libraries print goes to the child's stderr, which is discarded (the caller's messages
stay one line).  The child inherits the environment and the working folder, and is killed
after :data:`TIMEOUT_S`.

Where no child can be had (``sys.executable`` unknown, as in an embedded interpreter; the
operating system refuses the process; or the child cannot import this package), the reader runs
in the calling process instead, per call: the same values, without the crash isolation.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

from .errors import ParameterError, one_line

TIMEOUT_S = 120.0
#: the package's parent folder: put first on the child's import path, so the child imports this
#: very package whatever the caller's import path holds
_ROOT = str(Path(__file__).resolve().parents[1])

#: the child's program: it reads the request, answers on a duplicate of its stdout and sends
#: its own stdout to stderr (a C library that prints cannot corrupt the answer)
_BOOT = (
    "import os, pickle, sys\n"
    "out = os.fdopen(os.dup(1), 'wb')\n"
    "os.dup2(2, 1)\n"
    "req = pickle.load(sys.stdin.buffer)\n"
    "sys.path[:] = req['path']\n"
    "try:\n"
    "    from corpora import _isolated\n"
    "    req = pickle.loads(req['call'])\n"
    "except BaseException as exc:\n"
    "    pickle.dump(('unavailable', repr(exc)), out)\n"
    "    out.flush()\n"
    "    raise SystemExit(0)\n"
    "_isolated._serve(req, out)\n"
)


def _answer(fn, path, args):
    """(status, value) of ``fn(path, *args)``, as the child sends it."""
    try:
        return "ok", fn(path, *args)
    except ParameterError as exc:  # the file refused with its own message (e.g. too long)
        return "refused", str(exc)
    except Exception as exc:  # noqa: BLE001 - reported to the parent as a bad file
        return "error", one_line(exc)


def _serve(req: dict, out) -> None:
    """The child's work: the answer to ``req``, pickled to ``out``."""
    answer = _answer(req["fn"], req["file"], tuple(req["args"]))
    pickle.dump(answer, out, protocol=pickle.HIGHEST_PROTOCOL)
    out.flush()


def _in_child(fn, path, args):
    """(status, value) from a child process; None where no child can be had."""
    exe = sys.executable
    if not exe:
        return None
    call = pickle.dumps({"fn": fn, "file": str(path), "args": list(args)}, protocol=pickle.HIGHEST_PROTOCOL)
    req = pickle.dumps({"path": [_ROOT, *sys.path], "call": call}, protocol=pickle.HIGHEST_PROTOCOL)
    try:
        proc = subprocess.run([exe, "-I", "-c", _BOOT], input=req, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              timeout=TIMEOUT_S, close_fds=True, check=False)  # fmt: skip
    except subprocess.TimeoutExpired:
        return "timeout", None
    except OSError:  # no such interpreter, too many processes, no memory for one
        return None
    try:
        status, value = pickle.loads(proc.stdout)
    except Exception:  # noqa: BLE001 - no answer, or half of one: the child died on the file
        return "crash", None
    if status == "unavailable":  # the child could not import the package: no isolation to be had
        return None
    if proc.returncode != 0:
        return "crash", None
    return status, value


def call(fn, path, what: str, *args):
    """``fn(path, *args)`` in a child process (in this one where no child can be had; ``fn`` a
    module-level function of corpora); ParameterError if it fails or crashes (a ParameterError
    it raises itself keeps its message)."""
    answer = _in_child(fn, path, args)
    if answer is None:
        answer = _answer(fn, str(path), args)
    status, value = answer
    if status == "ok":
        return value
    if status == "refused":
        raise ParameterError(value)
    why = {"timeout": f"the reader did not finish in {TIMEOUT_S:g} s", "crash": "its reader crashed on it"}
    raise ParameterError(f"{path}: not a readable {what} ({why.get(status, value)})")
