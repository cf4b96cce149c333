"""uwbench, the batch scorer: tables from hand-made logs, real gst-launch runs on frames
rendered here (with a truth file), SIGINT, a real Dask cluster, resume after SIGKILL,
malformed experiment files. Runs under /usr/bin/python3 (./uwar test)."""
import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
sys.path.insert(0, os.path.join(ROOT, "pipelines"))

from uwbench import experiment, report  # noqa: E402

ENV = dict(os.environ, GST_PLUGIN_PATH=os.path.join(BUILD, "plugins"),
           GST_REGISTRY=os.path.join(BUILD, "registry-test-uwbench.bin"),
           PYTHONPATH=os.path.join(ROOT, "pipelines"), UWAR_BUILD=BUILD)


def have(*elements):
    return all(subprocess.run(["gst-inspect-1.0", e], env=ENV, capture_output=True).returncode == 0 for e in elements)


needs_elements = pytest.mark.skipif(not have("uwcountsink", "arucodetect", "uwgaussian"),
                                    reason="uwcountsink, arucodetect or uwgaussian is not built")


def read_csv(path):
    with open(path) as f:
        return list(csv.reader(f))


# ---------------------------------------------------------------- tables by hand

HAND_TOML = """
[experiment]
name = "hand"
[inputs]
env1 = "synth:env1?seconds=1"
env2 = "synth:env2?seconds=1"
[enhancers]
none = "none"
clahe = "clahe clip-limit=2"
[detectors]
aruco = "arucodetect"
[[grid]]
name = "g"
"""


def frame(i, ids, enh_us=0, det_us=0, truth=None):
    f = {"frame": i, "pts": i * 33333333, "markers": [{"family": "D", "id": k, "corners": [0] * 8} for k in ids],
         "times_us": {"det": det_us, "uwscenesrc0": 999999}}
    if enh_us:
        f["times_us"]["enh0"] = enh_us
    if truth is not None:
        f["truth"] = truth
    return f


def result(frames, rmse=0.0):
    return {"ok": True, "frames": frames,
            "summary": {"markers_found": sum(len(f["markers"]) for f in frames), "corner_rmse": rmse}}


def test_tables_from_hand_made_logs(tmp_path):
    path = tmp_path / "hand.toml"
    path.write_text(HAND_TOML)
    exp = experiment.load(str(path))
    t = lambda tp, fp, misses, sizes_found: {"tp": tp, "fp": fp, "misses": misses, "markers": [
        {"size_px": s, "found": fnd} for s, fnd in sizes_found]}
    results = {
        # env1, none: frame 0 {1,2}, frame 1 {1}; env1, clahe: frame 0 {1,3}, frame 1 {1,2}
        "env1__none__aruco": result([frame(0, [1, 2], det_us=2000, truth=t(2, 0, 1, [(10, True), (40, True), (40, False)])),
                                     frame(1, [1], det_us=4000, truth=t(1, 0, 2, [(10, True), (40, False), (40, False)]))],
                                    rmse=0.5),
        "env1__clahe__aruco": result([frame(0, [1, 3], 1000, 2000), frame(1, [1, 2], 3000, 2000)]),
        # env2: none finds nothing in its single frame, clahe finds {5}
        "env2__none__aruco": result([frame(0, [], det_us=1000)]),
        "env2__clahe__aruco": result([frame(0, [5], 1000, 1000)]),
    }
    tables, figures = report.build(exp, results)
    by = {tb.name: tb for tb in tables}

    # Table 1: none found {1,2}, {1}, {} -> 3; clahe: {1,3}, {1,2}, {5} -> 5. none-not-clahe: f0 {2}, f1 {} -> 1;
    # clahe-not-none: f0 {3}, f1 {2}, env2 {5} -> 3.
    t1 = by["table1_g"]
    assert t1.header == ["pipeline", "found", "none + aruco", "clahe + aruco"]
    assert t1.rows == [["none + aruco", 3, 0, 1], ["clahe + aruco", 5, 3, 0]]

    # Tables 3/4: totals per input x enhancer.
    t3 = by["table3_g_aruco"]
    assert t3.header == ["input", "none", "clahe"]
    assert t3.rows == [["env1", 3, 4], ["env2", 0, 1], ["total", 3, 5]]

    # Table 5: none: 3 markers / 3 frames, (2+4+1) ms / 3 frames; the source's time is not counted.
    # clahe: 5 / 3, (3 + 5 + 2) ms / 3.
    t5 = by["table5_g"]
    assert t5.rows[0][:4] == ["none + aruco", 3, 3, 1.0]
    assert t5.rows[0][4] == pytest.approx(7 / 3)
    assert t5.rows[1][:3] == ["clahe + aruco", 3, 5]
    assert t5.rows[1][3] == pytest.approx(5 / 3)
    assert t5.rows[1][4] == pytest.approx(10 / 3)

    # Truth: only env1/none has it: tp 3, fp 0, misses 3 -> recall 0.5, precision 1.
    tt = by["truth_g"]
    assert tt.rows == [["env1", "none + aruco", 2, 3, 0, 3, 0.5, 1.0, 0.5]]
    # Recall against size: size 10 (bin 8-16) 2 of 2, size 40 (bin 32-48) 1 of 4.
    rs = by["recall_size_g"]
    assert rs.rows == [["none + aruco", "8-16", 2, 2, 1.0], ["none + aruco", "32-48", 4, 1, 0.25]]

    names = [f[0] for f in figures]
    assert "figure3_g_env1_aruco" in names and "recall_size_g" in names
    assert all(png.startswith(b"\x89PNG") for _, _, png in figures)


def test_python_matcher_follows_the_same_rules():
    from uwbench.match import match_frame
    sq = lambda x, y, s: [x, y, x + s, y, x + s, y + s, x, y + s]
    truth = [{"family": "D", "id": 1, "corners": sq(0, 0, 40)}, {"family": "D", "id": 2, "corners": sq(100, 0, 40)}]
    det = [{"family": "D", "id": 1, "corners": sq(3, 4, 40)},   # 5 px off: matches at 5
           {"family": "D", "id": 1, "corners": sq(1, 0, 40)},   # closer duplicate: the match
           {"family": "D", "id": 3, "corners": sq(100, 0, 40)}]  # wrong id: FP + miss of id 2
    m = match_frame(truth, det, 5)
    assert (m["tp"], m["fp"], m["misses"]) == (1, 2, 1)
    assert m["markers"][0]["corner_error"] == pytest.approx(1.0)
    assert m["squared_corner_error"] == pytest.approx(4.0)
    assert m["markers"][0]["size_px"] == pytest.approx(40)


# ---------------------------------------------------------------- real runs

def render_frames(folder, n=8):
    """PNG frames with DICT_6X6_50 ids 1 (moving) and 2 (shrinking), and their truth."""
    import cv2
    import numpy as np
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_50)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "truth.jsonl", "w") as truth:
        for i in range(n):
            img = np.full((240, 320, 3), 255, np.uint8)
            markers = []
            for mid, x, y, side in ((1, 20 + 8 * (i % 20), 30, 64), (2, 200, 100, 80 - 6 * (i % 10))):
                img[y:y + side, x:x + side] = cv2.aruco.drawMarker(d, mid, side)[:, :, None]
                e = side - 1
                markers.append({"family": "DICT_6X6_50", "id": mid,
                                "corners": [x, y, x + e, y, x + e, y + e, x, y + e]})
            cv2.imwrite(str(folder / f"f_{i:03d}.png"), img)
            truth.write(json.dumps({"frame": i, "markers": markers}) + "\n")


def write_experiment(tmp_path, n_inputs=2, frames=8):
    inputs = []
    for k in range(n_inputs):
        render_frames(tmp_path / f"shots{k}", frames)
        inputs.append(f'clip{k} = "frames:shots{k}/f_%03d.png?fps=10"')
    path = tmp_path / "small.toml"
    path.write_text(f"""
[experiment]
name = "small"
[inputs]
{chr(10).join(inputs)}
[enhancers]
none = "none"
gauss = "gaussian sigma=1"
[detectors]
aruco = "arucodetect"
[[grid]]
name = "g"
""")
    return path


def score(exp, out, *args, wait=True):
    cmd = [sys.executable, "-m", "uwbench", str(exp), "--out", str(out), "--no-progress", *args]
    if not wait:
        return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)


def numbers(out):
    """Every CSV of a report, as text: the numbers two reports must share."""
    return {p: (out / p).read_text() for p in sorted(os.listdir(out)) if p.endswith(".csv")}


@needs_elements
def test_local_run_with_truth_file(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1)
    out = tmp_path / "out"
    r = score(exp, out, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(out / "runs")) == ["clip0__gauss__aruco.json", "clip0__none__aruco.json"]
    t3 = read_csv(out / "table3_g_aruco.csv")
    assert t3[0] == ["input", "none", "gauss"]
    assert t3[1] == ["clip0", "16", "16"]  # both markers in all 8 frames
    truth = read_csv(out / "truth_g.csv")
    row = {r[1]: r for r in truth[1:]}["none + aruco"]
    assert row[2:6] == ["8", "16", "0", "0"]
    assert float(row[6]) == 1.0 and float(row[8]) < 0.5
    t5 = read_csv(out / "table5_g.csv")
    assert t5[1][:4] == ["none + aruco", "8", "16", "2.0"] and float(t5[1][4]) > 0
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "<img" in html
    assert "Table 1" in (out / "report.md").read_text()
    assert (out / "figure3_g_clip0_aruco.png").read_bytes().startswith(b"\x89PNG")


@needs_elements
def test_failed_run_is_reported_and_retried(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    text = exp.read_text().replace('gauss = "gaussian sigma=1"', 'gauss = "median window=4"')
    exp.write_text(text)
    out = tmp_path / "out"
    r = score(exp, out)
    assert r.returncode == 1
    failed = json.loads((out / "runs" / "clip0__gauss__aruco.failed.json").read_text())
    assert "window" in failed["error"] or "4" in failed["error"], failed["error"]
    assert "clip0__gauss__aruco" in (out / "report.md").read_text()
    # Fixed experiment: the failed run runs again, the done one is kept.
    exp.write_text(text.replace("median window=4", "median window=3"))
    done_before = (out / "runs" / "clip0__none__aruco.json").stat().st_mtime_ns
    r = score(exp, out)
    assert r.returncode == 0, r.stderr
    assert not (out / "runs" / "clip0__gauss__aruco.failed.json").exists()
    assert (out / "runs" / "clip0__none__aruco.json").stat().st_mtime_ns == done_before


@needs_elements
def test_resume_after_sigkill(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=3, frames=30)
    ref = tmp_path / "ref"
    assert score(exp, ref, "--jobs", "2").returncode == 0
    out = tmp_path / "out"
    # A half-written result (never renamed) and a truncated one must not count.
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "clip2__none__aruco.json.tmp.1").write_text('{"ok": true, "key": "clip2__none')
    (out / "runs" / "clip2__gauss__aruco.json").write_text('{"ok": true, "key": "clip2__gau')
    p = score(exp, out, "--jobs", "1", wait=False)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [f for f in os.listdir(out / "runs") if f.endswith("aruco.json") and f != "clip2__gauss__aruco.json"]
        if len(done) >= 2:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert len(done) < 6, "the scorer finished before it could be killed"
    r = score(exp, out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    runs = sorted(f for f in os.listdir(out / "runs") if f.endswith(".json"))
    assert runs == sorted(f"clip{k}__{e}__aruco.json" for k in range(3) for e in ("none", "gauss"))
    for f in runs:  # each present exactly once, complete
        assert len(json.loads((out / "runs" / f).read_text())["frames"]) == 30
    a, b = numbers(ref), numbers(out)
    # Times differ between runs; every marker count must not.
    a.pop("table5_g.csv"), b.pop("table5_g.csv")
    assert a == b


def ancestors(pid):
    out = set()
    while pid > 1:
        try:
            with open(f"/proc/{pid}/stat") as f:
                pid = int(f.read().rsplit(")", 1)[1].split()[1])
        except OSError:
            break
        out.add(pid)
    return out


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


needs_dask = pytest.mark.skipif(not shutil.which("dask-scheduler") or not shutil.which("dask-worker"),
                                reason="python3-distributed (dask-scheduler, dask-worker) is not installed")


class DaskCluster:
    """A scheduler and `workers` dask-worker commands (each a nanny with one worker
    process) on localhost, for the length of a with-block."""

    def __init__(self, tmp_path, workers=2):
        self.tmp, self.n = tmp_path, workers
        self.addr = f"tcp://127.0.0.1:{free_port()}"

    def __enter__(self):
        self.logs = open(self.tmp / "dask.log", "w")
        port = self.addr.rsplit(":", 1)[1]
        self.procs = [subprocess.Popen(["dask-scheduler", "--host", "127.0.0.1", "--port", port,
                                        "--dashboard-address", ":0", "--no-show"], env=ENV,
                                       stdout=self.logs, stderr=self.logs)]
        for _ in range(self.n):
            self.procs.append(subprocess.Popen(["dask-worker", self.addr, "--nthreads", "1", "--no-dashboard",
                                                "--local-directory", str(self.tmp / "dask-work")],
                                               env=ENV, stdout=self.logs, stderr=self.logs, cwd=str(self.tmp)))
        from distributed import Client
        with Client(self.addr, timeout=60) as c:
            c.wait_for_workers(self.n, timeout=60)
        return self

    def nannies(self):
        return {p.pid for p in self.procs[1:]}

    def log(self):
        self.logs.flush()
        return (self.tmp / "dask.log").read_text()[-3000:]

    def __exit__(self, *exc):
        for p in reversed(self.procs):
            p.terminate()
        for p in reversed(self.procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.logs.close()


def gst_launch_children():
    """pid -> parent pid of every gst-launch-1.0 process."""
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            name = stat[stat.index("(") + 1:stat.rindex(")")]
            if name.startswith("gst-launch"):
                out[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
    return out


@needs_elements
@needs_dask
def test_dask_cluster_gives_the_same_numbers(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=2, frames=6)
    with DaskCluster(tmp_path) as cluster:
        remote, local = tmp_path / "remote", tmp_path / "local"
        r = score(exp, remote, "--scheduler", cluster.addr)
        assert r.returncode == 0, r.stderr + cluster.log()
        # The runs ran in the workers' processes (children of the dask-worker commands).
        for f in os.listdir(remote / "runs"):
            pid = json.loads((remote / "runs" / f).read_text())["pid"]
            assert cluster.nannies() & ancestors(pid), f"{f} ran in process {pid}, not under a dask-worker"
        assert score(exp, local, "--jobs", "2").returncode == 0
        a, b = numbers(remote), numbers(local)
        assert len(a) >= 4
        a.pop("table5_g.csv"), b.pop("table5_g.csv")
        assert a == b


@needs_elements
@needs_dask
def test_dask_worker_killed_mid_run(tmp_path):
    """A worker process SIGKILLed while its run's pipeline is going: its nanny restarts it,
    the scheduler hands the run to a worker again, and the report is complete, every run
    once, with the numbers of an undisturbed local run."""
    exp = write_experiment(tmp_path, n_inputs=3, frames=30)
    ref = tmp_path / "ref"
    assert score(exp, ref, "--jobs", "2").returncode == 0
    with DaskCluster(tmp_path) as cluster:
        out = tmp_path / "out"
        p = score(exp, out, "--scheduler", cluster.addr, wait=False)
        killed = None
        deadline = time.time() + 120
        while killed is None and time.time() < deadline and p.poll() is None:
            for pid, parent in gst_launch_children().items():
                if cluster.nannies() & ancestors(pid):
                    os.kill(parent, signal.SIGKILL)  # the worker process running run_one
                    killed = parent
                    break
            time.sleep(0.01)
        stdout, stderr = p.communicate(timeout=300)
        assert killed is not None, "no run was caught running on a worker"
        assert p.returncode == 0, stderr + cluster.log()
    runs = sorted(f for f in os.listdir(out / "runs") if f.endswith(".json"))
    assert runs == sorted(f"clip{k}__{e}__aruco.json" for k in range(3) for e in ("none", "gauss"))
    for f in runs:
        r = json.loads((out / "runs" / f).read_text())
        assert r["pid"] != killed
        assert len(r["frames"]) == 30
    a, b = numbers(ref), numbers(out)
    a.pop("table5_g.csv"), b.pop("table5_g.csv")
    assert a == b


# ---------------------------------------------------------------- SIGINT

@pytest.mark.skipif(not have("uwcountsink", "arucodetect"), reason="uwcountsink or arucodetect is not built")
@pytest.mark.parametrize("with_eos", [True, False])
def test_sigint_still_writes_the_summary(tmp_path, with_eos):
    frames, summary = tmp_path / "f.jsonl", tmp_path / "s.json"
    cmd = ["gst-launch-1.0"] + (["-e"] if with_eos else []) + [
        "videotestsrc", "is-live=true", "pattern=ball", "!", "video/x-raw,width=160,height=120,framerate=30/1",
        "!", "videoconvert", "!", "arucodetect", "!", "uwcountsink", f"location={frames}",
        f"summary-location={summary}"]
    p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while time.time() < deadline and (not frames.exists() or len(frames.read_text().splitlines()) < 5):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    p.wait(timeout=30)
    s = json.loads(summary.read_text())
    n = len(frames.read_text().splitlines())
    assert s["frames"] == n >= 5
    # -e turns SIGINT into EOS: the stream ended properly. Without it the pipeline is
    # just stopped, and the summary says so.
    assert s["complete"] is with_eos


# ---------------------------------------------------------------- bad experiment files

def test_malformed_experiment_names_its_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[inputs]\nenv1 = "synth:env1"\nenv2 = synth:env2\n')
    r = subprocess.run([sys.executable, "-m", "uwbench", str(bad)], env=ENV, capture_output=True, text=True)
    assert r.returncode == 2
    assert str(bad) in r.stderr and "line 3" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("text, words", [
    ('[inputs]\na = "synth:env1"\n[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n'
     '[[grid]]\nenhancers = ["clahe"]\n', "unknown enhancer 'clahe'"),
    ('[inputs]\na = "synth:env1?seconds=-1"\n[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n',
     "seconds and fps must be > 0"),
    ('[inputs]\na = "synth:env1"\n[enhancers]\nnone = "none"\n', "[detectors] is missing"),
    ('[inputs]\na = "synth:env1"\n[enhancers]\nx = "clahe 2"\n[detectors]\nd = "arucodetect"\n',
     "'2' in enhancer preset"),
])
def test_experiment_errors_name_the_problem(tmp_path, text, words):
    p = tmp_path / "e.toml"
    p.write_text(text)
    with pytest.raises(experiment.ExperimentError) as e:
        experiment.load(str(p))
    assert words in str(e.value) and str(p) in str(e.value)


def test_chapter_experiments_parse():
    for name in ("chapter", "quick"):
        exp = experiment.load(os.path.join(ROOT, "pipelines", "experiments", name + ".toml"))
        runs = experiment.runs(exp)
        assert len({r["key"] for r in runs}) == len(runs)
        assert {"env1", "env2", "env3", "env4"} <= set(exp.inputs)
        # First test: the original and the ten enhancers, with ARUco, on every environment.
        first = next(g for g in exp.grids if g.name == "first")
        assert len(first.enhancers) == 11 and first.detectors == ["aruco"] and len(first.inputs) == 4
        for r in runs:
            assert r["pipeline"].startswith("uwscenesrc environment=")


def test_synthetic_inputs_are_the_shortened_environments(tmp_path):
    """synth:envN?seconds=S is what ./uwar synth --seconds S writes: the environment's own
    frame rate and its whole camera path in S seconds (not the first S seconds of it)."""
    p = tmp_path / "s.toml"
    p.write_text('[inputs]\na = "synth:env3?seconds=3"\nb = "synth:env2?seconds=3&path-duration=85"\n'
                 'c = "synth:env1?seconds=2&fps=25"\n'
                 '[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n')
    exp = experiment.load(str(p))
    a, b, c = exp.inputs["a"].launch, exp.inputs["b"].launch, exp.inputs["c"].launch
    assert "num-buffers=72 " in a and "path-duration=3 " in a and "framerate=24/1" in a
    assert "num-buffers=90 " in b and "path-duration=85 " in b and "path-duration=3" not in b
    assert "num-buffers=50 " in c and "framerate=25/1" in c
