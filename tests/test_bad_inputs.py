"""The bad-input corpus (tests/data/bad, made by make_bad.py): every case exits with status 2,
one line on stderr naming the file (or the key) and what is wrong, no traceback, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from synth.cli import main

BAD = Path(__file__).resolve().parent / "data" / "bad"
CASES = json.loads((BAD / "cases.json").read_text())


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 40
    kinds = {c["file"].rsplit(".", 1)[-1] for c in CASES}
    assert {"csv", "tsv", "wav", "mat", "edf", "bdf", "toml"} <= kinds


@pytest.mark.parametrize("case", CASES, ids=[c["file"] for c in CASES])
def test_bad_input(tmp_path, capsys, case):
    path = BAD / case["file"]
    out = tmp_path / "out"
    status = main(["run", str(path), *case["args"], "-o", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    err = [line for line in err if not line.startswith(str(path) + ":") or "error" in line]  # EMG log lines
    assert status == 2
    assert len(err) == 1, err
    assert err[0].startswith("synth: error: ") and "Traceback" not in err[0]
    assert str(path) in err[0], err[0]
    assert case["fragment"] in err[0], err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_an_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = blocker / "run"
    assert main(["run", str(BAD.parent.parent.parent / "examples" / "modal_i.toml"), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(blocker) in err[0] and "cannot create" in err[0]


def test_errors_from_a_real_process_have_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "synth", "run", str(BAD / "nan.csv"), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
