"""pipelines/auto_replay.py and bench/auto_replay, as docs/uwauto.md gives them: the fixed runs'
per-frame detections of a scorer's results folder replayed through uwauto's chooser."""
import json
import os
import re
import subprocess
import sys

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
REPLAY = os.path.join(BUILD, "bench", "auto_replay")


def write_run(folder, name, enhancer, per_frame):
    """A run file as ./uwar score writes it: per frame, the detections and the truth's counts."""
    frames = []
    for f, ids in enumerate(per_frame):
        frames.append({"frame": f, "markers": [{"family": "DICT_6X6_50", "id": i, "corners": [0] * 8} for i in ids],
                       "truth": {"tp": len(ids), "fp": 0, "misses": 4 - len(ids)}})
    with open(os.path.join(folder, name + ".json"), "w") as out:
        json.dump({"ok": True, "input": "clip", "enhancer": enhancer, "detector": "uwaruco", "frames": frames}, out)


def test_a_results_folders_fixed_runs_replay_through_the_chooser_and_it_settles_on_the_better_arm(tmp_path):
    if not os.path.exists(REPLAY):
        pytest.skip(f"{REPLAY} not built")
    runs = tmp_path / "results" / "runs"
    runs.mkdir(parents=True)
    # none finds one marker a frame, CLAHE 2 three (ids seen every frame: trusted)
    write_run(str(runs), "a", "original", [[0]] * 300)
    write_run(str(runs), "b", "clahe2", [[0, 1, 2]] * 300)
    out = tmp_path / "replay"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "pipelines", "auto_replay.py"), str(tmp_path / "results"),
                        str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    cell = out / "clip__uwaruco.txt"
    assert cell.exists(), p.stdout
    lines = cell.read_text().splitlines()
    assert len(lines) == 600 and lines[0].split()[:5] in (["none", "0", "1", "0", "1"], ["clahe2", "0", "3", "0", "3"])
    r = subprocess.run([REPLAY, str(cell)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = re.search(r"^auto\s+(\d+) true\s+(\d+) false.*of the best \((\w+)\).*ends on (\w+)", r.stdout, re.M)
    assert m, r.stdout
    assert m.group(3) == "clahe2" and m.group(4) == "clahe2", r.stdout
    assert int(m.group(1)) >= 0.9 * 900, r.stdout
    # A setting given as key=value changes the replay: never probing keeps none.
    r0 = subprocess.run([REPLAY, str(cell), "probe_share=0"], capture_output=True, text=True)
    assert re.search(r"^auto\s+300 true", r0.stdout, re.M), r0.stdout
    bad = subprocess.run([REPLAY, str(cell), "no_such=1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown setting" in bad.stderr
