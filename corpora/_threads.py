"""One piece of work on a second thread beside the caller's (corpora's ``threads = 2``)."""

from __future__ import annotations

import threading


def beside(fn, name: str):
    """Start ``fn()`` on a thread named ``name``; returns a function that waits for it (however
    often a Ctrl-C interrupts the wait) and returns its value or raises its error.  Where no
    thread can be started, ``fn()`` runs when its value is asked for, on the caller's thread."""
    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 -- raised on the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=target, name=name, daemon=True)
    try:
        thread.start()
    except RuntimeError:  # (no thread to be had: the work is done in turn)
        thread = None

    def result():
        if thread is None:
            return fn()
        pending = None
        while thread.is_alive():
            try:
                thread.join()
            except BaseException as exc:  # noqa: BLE001 -- the thread's work is short: wait for it, then go on
                pending = pending or exc
        if pending is not None:
            raise pending
        if "error" in box:
            raise box["error"]
        return box["value"]

    return result
