"""Issue 18: a Dask worker killed mid-sweep (SIGKILL) costs only time: the sweep finishes, each
run is one row of results.csv, and the table is byte for byte that of an undisturbed sweep.
(synth.sweep.experiments' module docstring says what is promised.)"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil  # a dependency of distributed
import pytest

from synth.results.io import write_csv_table
from synth.sweep import experiments

SYNTH = [sys.executable, "-m", "synth"]

# a config-only grid of 8 runs of 1.5 s: 8 tasks of one run each on 2 workers (runs_per_task)
EXPERIMENT = """
[base]
config = "c.toml"

[factors]
"lungs.pressure_Pa" = [800, 1000, 1200, 1400]
vowel = ["i", "aa"]

[measures]
max_syllables = 2
"""
N_RUNS = 8


def _experiment(tmp_path):
    (tmp_path / "c.toml").write_text("duration_s = 1.5\n")
    p = tmp_path / "e.toml"
    p.write_text(EXPERIMENT)
    return p


def _lines(table: Path) -> int:
    return len(table.read_text().splitlines()) if table.exists() else 0


def _dask_workers(pid: int) -> list:
    """The worker processes of the sweep's local cluster: its children started by
    multiprocessing's spawn (the nannies live in the sweep process itself)."""
    kids = psutil.Process(pid).children()
    return [k for k in kids if any("multiprocessing.spawn" in a for a in k.cmdline())]


def _undisturbed_table(exp_path, table: Path) -> None:
    """The table of an undisturbed sweep, without Dask: each run computed here, one after the
    other (run_one, what a worker runs), written as the sweep writes its table.  (That sweeps on
    1 and 2 workers give the same bytes is tests/test_sweep.py's.)"""
    exp = experiments.load_experiment(exp_path)
    cols = experiments.columns(exp)
    rows = {}
    for run in experiments.design_runs(exp):
        row = experiments.run_one(exp, run)
        rows[run["run_id"]] = {c: experiments.csv_field(row.get(c, "")) for c in cols}
    write_csv_table(table, cols, rows)


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_costs_only_time(tmp_path):
    """8 runs on 2 workers; once the first run is in results.csv, one worker process is killed
    (SIGKILL: no clean-up, as the kernel's OOM killer or a crash).  The sweep still exits 0 with
    8 ok runs, each once, and results.csv is byte for byte the undisturbed table (no column of
    results.csv holds a wall time, so nothing is left out of the comparison)."""
    exp = _experiment(tmp_path)
    out = tmp_path / "out"
    table = out / "results.csv"
    cmd = [*SYNTH, "sweep", str(exp), "-o", str(out), "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.time() + 240
        while _lines(table) < 2 and proc.poll() is None and time.time() < deadline:  # header + a first run
            time.sleep(0.02)
        workers = _dask_workers(proc.pid)
        done_at_kill = _lines(table) - 1
        assert len(workers) == 2, [w.cmdline() for w in workers]
        os.kill(workers[0].pid, signal.SIGKILL)  # a worker busy with its next run: half the runs are to come
        assert 1 <= done_at_kill <= N_RUNS // 2, done_at_kill
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert not workers[0].is_running()
    assert proc.returncode == 0, stderr[-2000:]
    assert stdout.splitlines()[0].startswith(f"{N_RUNS} runs (0 failed) in {table}")
    assert "Traceback" not in stderr and "ERROR" not in stderr, stderr[-2000:]  # Dask's log stays quiet
    with open(table, newline="") as f:
        assert [int(r["run_id"]) for r in csv.DictReader(f)] == list(range(N_RUNS))  # each run once, in order
    _undisturbed_table(exp, tmp_path / "undisturbed.csv")
    assert table.read_bytes() == (tmp_path / "undisturbed.csv").read_bytes()


def test_a_run_delivered_twice_is_one_row():
    """Rows are kept by run id: a task's rows delivered again (a task run twice) add nothing."""
    import io

    cols = ["run_id", "x", "status"]
    done, buf = {}, io.StringIO()
    w = csv.writer(buf)
    rows = [{"run_id": 0, "x": 1.5, "status": "ok"}, {"run_id": 1, "x": float("nan"), "status": "ok"}]
    assert experiments._record(rows, done, cols, w) == 2
    assert experiments._record(rows[1:], done, cols, w) == 0
    assert buf.getvalue().splitlines() == ["0,1.5,ok", "1,,ok"]
    assert done == {0: {"run_id": "0", "x": "1.5", "status": "ok"}, 1: {"run_id": "1", "x": "", "status": "ok"}}


class _Flaky:
    """A client whose tasks stand in for runs (no synthesis): a task of several runs that holds
    run 1, and every task of run 3, fail as tasks do whose workers kept dying."""

    def __init__(self, client):
        self.client = client

    def submit(self, fn, exp, batch, **kw):
        return self.client.submit(_flaky_batch, batch, **kw)


def _flaky_batch(batch):
    from types import SimpleNamespace

    from distributed import KilledWorker

    ids = [r["run_id"] for r in batch]
    if (1 in ids and len(ids) > 1) or 3 in ids:
        raise KilledWorker(f"task {ids}", SimpleNamespace(address="tcp://127.0.0.1:1"), 3)
    return [{"run_id": i, "status": "ok"} for i in ids]


def test_a_task_whose_workers_keep_dying_is_split_and_then_recorded_as_failed():
    from distributed import Client

    batches = [[{"run_id": i, "factors": {"vowel": "i"}} for i in ids] for ids in ([0, 1, 2], [3], [4])]
    got = []
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as c:
        experiments._gather(_Flaky(c), {}, batches, "0" * 64, got.append)
    rows = {r["run_id"]: r for rs in got for r in rs}
    assert sorted(rows) == [0, 1, 2, 3, 4] and sum(len(rs) for rs in got) == 5
    assert rows[3] == {"run_id": 3, "factor:vowel": "i", "status": "error: the Dask worker running it died 4 times, "
                       "each time it ran it (KilledWorker)"}  # fmt: skip
    assert all(rows[i]["status"] == "ok" for i in (0, 1, 2, 4))
