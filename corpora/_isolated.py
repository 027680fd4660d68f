"""Run a third-party file parser in a child process, so that a crash in its C code on a
malformed file becomes an error message instead of killing the caller.

scipy's MAT-file reader segfaults on some corrupted .mat files (found by the property tests in
tests/test_properties.py); HDF5 is known to do the same.  The child is spawned (not forked: the
caller may have threads, e.g. a Dask worker), reads the file and sends back plain numpy arrays.
"""

from __future__ import annotations

import multiprocessing as mp

from .errors import ParameterError

TIMEOUT_S = 120.0


def _child(conn, fn_name, path, args):
    from . import emg

    try:
        conn.send(("ok", getattr(emg, fn_name)(path, *args)))
    except ParameterError as exc:  # the file refused with its own message (e.g. too long)
        conn.send(("refused", str(exc)))
    except Exception as exc:  # reported to the parent as a bad file
        conn.send(("error", emg._one_line(exc)))
    finally:
        conn.close()


def call(fn_name: str, path, what: str, *args):
    """``corpora.emg.<fn_name>(path, *args)`` in a spawned process; ParameterError if it fails or
    crashes (a ParameterError it raises itself keeps its message)."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn_name, str(path), args), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(TIMEOUT_S):
            proc.kill()
            raise ParameterError(f"{path}: not a readable {what} (the reader did not finish in {TIMEOUT_S:g} s)")
        try:
            status, value = parent.recv()
        except EOFError:
            status, value = "crash", None
    finally:
        proc.join(10)
        parent.close()
    if status == "ok":
        return value
    if status == "refused":
        raise ParameterError(value)
    if status == "crash" or proc.exitcode not in (0, None):
        raise ParameterError(f"{path}: not a readable {what} (its reader crashed on it)")
    raise ParameterError(f"{path}: not a readable {what} ({value})")
