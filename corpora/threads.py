"""One piece of work on a second thread beside the caller's: corpora's ``threads = 2``, and
synth's run folders (the WAV, the EMG file's hash, the figure's first phase)."""

from __future__ import annotations

import threading


def join(thread) -> None:
    """Join ``thread``; a Ctrl-C meanwhile waits for it too, then is raised."""
    pending = None
    while thread.is_alive():
        try:
            thread.join()
        except BaseException as exc:  # noqa: BLE001 -- the thread's work is short: wait for it, then go on
            pending = pending or exc
    if pending is not None:
        raise pending


def beside(fn, name: str, *, start: bool = True, fallback: bool = True):
    """Start ``fn()`` on a daemon thread named ``name``; returns a function that waits for it
    (however often a Ctrl-C interrupts the wait: the Ctrl-C is raised after) and returns its
    value or raises its error, each time it is called.

    ``start = False``: no thread; ``fn()`` runs when its value is first asked for, on the
    caller's thread, once.  Where no thread can be started, the same (``fallback``), or the
    RuntimeError of ``Thread.start`` is raised (``fallback = False``)."""
    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 -- raised on the caller's thread
            box["error"] = exc

    thread = None
    if start:
        thread = threading.Thread(target=target, name=name, daemon=True)
        try:
            thread.start()
        except RuntimeError:  # (no thread to be had: the work is done in turn)
            if not fallback:
                raise
            thread = None

    def result():
        if thread is None:
            if not box:
                target()
        else:
            join(thread)
        if "error" in box:
            raise box["error"]
        return box["value"]

    return result
