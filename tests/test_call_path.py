"""``synth run``'s call path flows one way: sources, scenario, engine, sink and products are
entered in that order, and none is called from a later one; the EMG file is opened once.

A fresh process traces the run with ``sys.setprofile`` (and ``threading.setprofile``, for the
pipelined run's and the products' threads) and counts the EMG file's opens with an audit hook, so
that nothing leaks into the pytest process.  A call is attributed to the nearest frame below it
that belongs to a room; modules in no room are shared utilities that anyone may call: the
configuration (synth.scenario.config), the errors, the run folder's files (synth.results.io),
the Model value and the fold registry (synth.engine.model, synth.engine.folds), the digital
filters (corpora.filters), and the physics packages.  An import's module code (class bodies,
module-level calls) is left to tests/test_layout.py's import graph.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import corpora

ROOT = Path(__file__).parents[1]

#: the rooms in the order the data flows, by module (a module and its submodules)
ROOMS = (
    ("sources", ("synth.scenario.sources", "corpora.formats", "corpora.processing", "corpora.emg", "corpora.numtext")),
    ("scenario", ("synth.scenario.core", "synth.scenario.writing", "synth.scenario.phones")),
    ("engine", ("synth.engine.engine", "synth.engine.pipeline", "synth.engine.kernels", "synth.engine.noise",
                "synth.engine.coupling", "synth.engine.progress")),
    ("sink", ("synth.results.sink", "synth.results.taps", "synth.results.npzstream", "synth.results.provenance")),
    ("products", ("synth.products", "synth.display")),
)  # fmt: skip

CHILD = r"""
import collections, json, os, sys, threading
ROOMS = json.loads(sys.argv[4])
emg = os.path.realpath(sys.argv[1])
opens, seen, back, late, rooms = [], [], collections.Counter(), collections.Counter(), {}
sys.addaudithook(lambda ev, a: ev == "open" and isinstance(a[0], (str, bytes, os.PathLike))
                 and os.path.realpath(os.fsdecode(a[0])) == emg and opens.append(1))

def room(frame):
    mod = frame.f_globals.get("__name__", "")
    if mod not in rooms:
        rooms[mod] = next((i for i, (_, pre) in enumerate(ROOMS) if any(mod == p or mod.startswith(p + ".") for p in pre)),
                          None)
    return None if frame.f_code.co_filename.startswith("<") else rooms[mod]   # "<string>": a dataclass's made methods

def prof(frame, event, arg):
    if event != "call":
        return
    i = room(frame)
    if i is None or frame.f_code.co_name == "<module>":
        return
    f = frame.f_back
    while f is not None:                      # inside an import: the import graph's business
        if f.f_code.co_name == "<module>" and f.f_globals.get("__name__") != "__main__":
            return
        f = f.f_back
    b = frame.f_back
    while b is not None and room(b) is None:
        b = b.f_back
    j = None if b is None else room(b)
    if j is not None and j > i:               # a later room calling an earlier one
        back[f"{ROOMS[j][0]} -> {ROOMS[i][0]}: {b.f_code.co_qualname} -> {frame.f_code.co_qualname}"] += 1
    if j is None and threading.current_thread() is threading.main_thread() and seen and max(seen) > i:
        late[f"the driver -> {ROOMS[i][0]} after {ROOMS[max(seen)][0]}: {frame.f_code.co_qualname}"] += 1
    if i not in seen:
        seen.append(i)

threading.setprofile(prof)
sys.setprofile(prof)
from synth.cli import main
rc = main(["run", sys.argv[1], "-o", sys.argv[2], "--no-progress", "--threads", sys.argv[3]])
sys.setprofile(None)
threading.setprofile(None)
print(json.dumps({"rc": rc, "opens": len(opens), "order": [ROOMS[i][0] for i in seen], "back": dict(back),
                  "late": dict(late)}))
"""


@pytest.mark.slow
@pytest.mark.parametrize("threads", ["1", "2"])
def test_synth_run_flows_one_way_and_opens_the_emg_once(tmp_path, threads):
    emg = tmp_path / "emg.csv"  # a copy of the bundled EMG: its opens are this run's alone
    corpora.write_emg(emg, corpora.read_emg(corpora.HIHIHI_EMG))
    args = [sys.executable, "-c", CHILD, str(emg), str(tmp_path / "out"), threads, json.dumps(ROOMS)]
    r = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.splitlines()[-1])
    assert got["rc"] == 0
    assert got["order"] == [name for name, _ in ROOMS]  # first entries, in the order the data flows
    assert got["back"] == {}  # no room calls into an earlier one
    assert got["late"] == {}  # nor does the command, once a later room has been entered
    assert got["opens"] == 1  # the EMG file: read and hashed from the same bytes
    assert (tmp_path / "out" / "emg.npz").is_file() and (tmp_path / "out" / "figure.png").is_file()


def test_the_rooms_name_modules_that_exist():
    """A room whose module was renamed would trace nothing and pass: each must be a module or
    a package in the repository."""
    for name, prefixes in ROOMS:
        for mod in prefixes:
            path = ROOT.joinpath(*mod.split("."))
            assert path.with_suffix(".py").is_file() or (path / "__init__.py").is_file(), (name, mod)
