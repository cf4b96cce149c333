"""Regressions of tests/fuzz/fuzz_python.py's findings in uwbench's parsers, and a short
fuzz run of each (the 10-minute runs are in docs/reliability.md, "Fuzzing")."""
import os
import subprocess
import sys

import pytest

from uwbench import experiment, match

ROOT = os.environ.get("UWAR_ROOT", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))


def write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    return str(p)


def test_truth_of_uwscenesrc_with_corner_pairs_is_matchable(tmp_path):
    # uwscenesrc writes corners as [x, y] pairs; the matcher needs them flat (was a TypeError).
    p = write(tmp_path, "t.jsonl", b'{"frame": 2, "markers": [{"id": 3, "family": "D", '
                                   b'"corners": [[10, 10], [50, 10], [50, 50], [10, 50]], "visible": 1}]}\n')
    truth = match.load_truth(p)
    assert truth[2][0]["corners"] == [10, 10, 50, 10, 50, 50, 10, 50]
    m = match.match_frame(truth[2], truth[2], 5)
    assert (m["tp"], m["fp"], m["misses"]) == (1, 0, 0)


@pytest.mark.parametrize("line, what", [
    (b'{"frame": 0, "markers": [{"id": 1, "family": "D", "corners": [1, 2, 3]}]}', "corners"),
    (b'{"frame": 0, "markers": [{"id": 1, "family": "D", "corners": [1, 2, 3, 4, 5, 6, 7, NaN]}]}', "corners"),
    (b'{"frame": 0, "markers": [{"id": NaN, "family": "D", "corners": [0, 0, 0, 0, 0, 0, 0, 0]}]}', "id"),
    (b'{"frame": 0, "markers": [{"id": 1, "corners": [0, 0, 0, 0, 0, 0, 0, 0]}]}', "family"),
    (b'{"frame": Infinity}', "frame"),
    (b'{"frame": 0, "markers": 5.0}', "markers"),
    (b'{"frame": 0, "markers": [5]}', "family"),
    (b'{"frame": 0} \xff', "UTF-8|utf-8"),
])
def test_bad_truth_lines_fail_with_file_and_line(tmp_path, line, what):
    p = write(tmp_path, "t.jsonl", b'{"frame": 9, "markers": []}\n' + line + b"\n")
    with pytest.raises(ValueError, match=rf"t\.jsonl: line 2: not a truth record .*({what})"):
        match.load_truth(p)


@pytest.mark.parametrize("text, what", [
    (b'[inputs]\na = "synth:env1?seconds=nan"\n[enhancers]\nn = "none"\n[detectors]\nd = "uwaruco"\n', "seconds and fps"),
    (b'[inputs]\na = "synth:env1?fps=1e999"\n[enhancers]\nn = "none"\n[detectors]\nd = "uwaruco"\n', "seconds and fps"),
    (b'experiment = 5\n[inputs]\na = "synth:env1"\n', r"\[experiment\] must be a table"),
    (b'inputs = [1]\n', r"section \[inputs\] is missing, empty or not a table"),
    (b'[inputs]\na = { source = "v.mp4", truth = 3 }\n[enhancers]\nn = "none"\n[detectors]\nd = "uwaruco"\n', "truth must be a file name"),
    (b'grid = [1]\n[inputs]\na = "synth:env1"\n[enhancers]\nn = "none"\n[detectors]\nd = "uwaruco"\n', "grid must be an array"),
    (b'[inputs]\na = "synth:env1"\n[enhancers]\nn = "none"\n[detectors]\nd = "uwaruco"\n[[grid]]\ntables = 5\n', "tables must be a list"),
    (b'[inputs]\na = "synth:env1"\n# \xdd\xff\n', "line 3: not UTF-8 text"),
])
def test_bad_experiments_fail_with_own_error(tmp_path, text, what):
    p = write(tmp_path, "e.toml", text)
    with pytest.raises(experiment.ExperimentError, match=what) as e:
        experiment.load(p)
    assert str(e.value).startswith(p + ": ")


@pytest.mark.parametrize("parser", ["experiment", "truth"])
def test_short_fuzz_run_finds_nothing(tmp_path, parser):
    r = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "fuzz", "fuzz_python.py"), parser, "3",
                        "--findings", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 findings" in r.stdout
