"""uwbench, the batch scorer: tables from hand-made logs, real gst-launch runs on frames
rendered here (with a truth file), SIGINT, a real Dask cluster of plain dask-workers, resume
after SIGKILL, malformed experiment files. Runs under /usr/bin/python3 (./uwar test), with
uwbench imported as a package (PYTHONPATH=pipelines, as ./uwar test sets it, or installed)."""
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

from uwbench import experiment, report

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

ENV = dict(os.environ, GST_PLUGIN_PATH=os.path.join(BUILD, "plugins"),
           GST_REGISTRY=os.path.join(BUILD, "registry-test-uwbench.bin"),
           PYTHONPATH=os.path.join(ROOT, "pipelines"), UWAR_BUILD=BUILD)
# Plain workers: no PYTHONPATH, nothing of the checkout but the built plugins.
WORKER_ENV = {k: v for k, v in ENV.items() if k not in ("PYTHONPATH", "UWAR_BUILD", "UWAR_ROOT")}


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


def keyed(results):
    """{"in/enh/det": result} -> results by key, each knowing its coordinates (as the runner writes them)."""
    out = {}
    for n, (coords, r) in enumerate(results.items()):
        i, e, d = coords.split("/")
        out[f"k{n}"] = dict(r, key=f"k{n}", input=i, enhancer=e, detector=d)
    return out


def test_tables_from_hand_made_logs(tmp_path):
    path = tmp_path / "hand.toml"
    path.write_text(HAND_TOML)
    exp = experiment.load(str(path))
    t = lambda tp, fp, misses, sizes_found: {"tp": tp, "fp": fp, "misses": misses, "markers": [
        {"size_px": s, "found": fnd} for s, fnd in sizes_found]}
    results = keyed({
        # env1, none: frame 0 {1,2}, frame 1 {1}; env1, clahe: frame 0 {1,3}, frame 1 {1,2}
        "env1/none/aruco": result([frame(0, [1, 2], det_us=2000, truth=t(2, 0, 1, [(10, True), (40, True), (40, False)])),
                                     frame(1, [1], det_us=4000, truth=t(1, 0, 2, [(10, True), (40, False), (40, False)]))],
                                    rmse=0.5),
        "env1/clahe/aruco": result([frame(0, [1, 3], 1000, 2000), frame(1, [1, 2], 3000, 2000)]),
        # env2: none finds nothing in its single frame, clahe finds {5}
        "env2/none/aruco": result([frame(0, [], det_us=1000)]),
        "env2/clahe/aruco": result([frame(0, [5], 1000, 1000)]),
    })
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
    # Recall against size, per input and pooled: size 10 (bin 8-16) 2 of 2, size 40 (bin 32-48) 1 of 4.
    rs = by["recall_size_g"]
    assert rs.rows == [["env1", "none + aruco", "8-16", 2, 2, 1.0], ["env1", "none + aruco", "32-48", 4, 1, 0.25],
                       ["all", "none + aruco", "8-16", 2, 2, 1.0], ["all", "none + aruco", "32-48", 4, 1, 0.25]]
    assert "thread CPU time" in t5.note and t5.header[4] == "cpu_ms_per_frame"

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
    from aruco_markers import dictionary, marker_image
    d = dictionary()
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "truth.jsonl", "w") as truth:
        for i in range(n):
            img = np.full((240, 320, 3), 255, np.uint8)
            markers = []
            for mid, x, y, side in ((1, 20 + 8 * (i % 20), 30, 64), (2, 200, 100, 80 - 6 * (i % 10))):
                img[y:y + side, x:x + side] = marker_image(d, mid, side)[:, :, None]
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
    if not wait:  # a Ctrl-C must reach it even when these tests were started with '&' (SIGINT ignored)
        return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)


def run_files(out, failed=False):
    """(input, enhancer, detector) -> (file name, result) of this experiment's runs in out/runs
    (runs.json names them; results of earlier settings stay beside them, under their keys)."""
    got = {}
    for e in json.loads((out / "runs.json").read_text())["runs"]:
        if (e["status"] == "failed") != failed:
            continue
        name = e["key"] + (".failed.json" if failed else ".json")
        r = json.loads((out / "runs" / name).read_text())
        assert r["key"] == e["key"] and (r["input"], r["enhancer"], r["detector"]) == (
            e["input"], e["enhancer"], e["detector"])
        got[(r["input"], r["enhancer"], r["detector"])] = (name, r)
    return got


def numbers(out):
    """Every CSV of a report, as text: the numbers two reports must share."""
    return {p: (out / p).read_text() for p in sorted(os.listdir(out)) if p.endswith(".csv")}


@needs_elements
def test_local_run_with_truth_file(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1)
    out = tmp_path / "out"
    r = score(exp, out, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert sorted(run_files(out)) == [("clip0", "gauss", "aruco"), ("clip0", "none", "aruco")]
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
    _, failed = run_files(out, failed=True)[("clip0", "gauss", "aruco")]
    assert "window" in failed["error"] or "4" in failed["error"], failed["error"]
    assert "clip0 / gauss / aruco" in (out / "report.md").read_text()
    # Fixed experiment: the failed run runs again, the done one is kept.
    exp.write_text(text.replace("median window=4", "median window=3"))
    name, _ = run_files(out)[("clip0", "none", "aruco")]
    done_before = (out / "runs" / name).stat().st_mtime_ns
    r = score(exp, out)
    assert r.returncode == 0, r.stderr
    assert "Failed runs" not in (out / "report.md").read_text()
    assert ("clip0", "gauss", "aruco") in run_files(out)
    assert (out / "runs" / name).stat().st_mtime_ns == done_before


@needs_elements
def test_resume_after_sigkill(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=3, frames=30)
    ref = tmp_path / "ref"
    assert score(exp, ref, "--jobs", "2").returncode == 0
    out = tmp_path / "out"
    # A half-written result (never renamed) and a truncated one must not count.
    (out / "runs").mkdir(parents=True)
    ref_runs = run_files(ref)
    k_none, k_gauss = ref_runs[("clip2", "none", "aruco")][0], ref_runs[("clip2", "gauss", "aruco")][0]
    (out / "runs" / (k_none + ".tmp.1")).write_text('{"ok": true, "key": "clip2__none')
    (out / "runs" / k_gauss).write_text('{"ok": true, "key": "clip2__gau')
    p = score(exp, out, "--jobs", "1", wait=False)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [f for f in os.listdir(out / "runs") if f.endswith(".json") and f != k_gauss]
        if len(done) >= 2:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert len(done) < 6, "the scorer finished before it could be killed"
    r = score(exp, out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    runs = run_files(out)  # each present exactly once, complete
    assert sorted(runs) == sorted((f"clip{k}", e, "aruco") for k in range(3) for e in ("none", "gauss"))
    for name, res in runs.values():
        assert len(res["frames"]) == 30
    a, b = numbers(ref), numbers(out)
    # Times differ between runs; every marker count must not.
    a.pop("table5_g.csv"), b.pop("table5_g.csv")
    assert a == b


@needs_elements
def test_ctrl_c_stops_the_scorer_at_once_keeps_the_finished_runs_and_the_next_start_reuses_them(tmp_path):
    # A user's Ctrl-C: the scorer used to run every queued run, discard them all and die with a
    # traceback.
    exp = write_experiment(tmp_path, n_inputs=3, frames=30)
    out = tmp_path / "out"
    p = score(exp, out, "--jobs", "1", "--group", "1", wait=False)
    deadline = time.time() + 120
    saved = []
    while time.time() < deadline and not saved:
        saved = [f for f in os.listdir(out / "runs") if f.endswith(".json")] if (out / "runs").is_dir() else []
        time.sleep(0.02)
    assert saved, "no run finished within 120 s"
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert time.time() - t0 < 15, "the scorer went on after Ctrl-C"
    assert "interrupted" in err and "Traceback" not in err, err
    kept = sorted(f for f in os.listdir(out / "runs") if f.endswith(".json") and not f.endswith(".failed.json"))
    assert 1 <= len(kept) < 6 and not any(f.endswith(".failed.json") for f in os.listdir(out / "runs")), kept
    time.sleep(1)  # nothing of the stopped scorer writes on
    assert sorted(f for f in os.listdir(out / "runs") if f.endswith(".json")) == kept
    r = score(exp, out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert f"({len(kept)} reused)" in r.stderr, r.stderr


@needs_elements
def test_an_elements_warning_reaches_the_run_page_and_the_report(tmp_path):
    # gst-launch -q hid them: uwpose's 'no pose' on an input without a camera left the AR table
    # absent with no reason given (found by a new user).
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    exp.write_text(exp.read_text().replace('aruco = "arucodetect"', 'aruco = "arucodetect ! uwpose calibration=from-truth"'))
    out = tmp_path / "out"
    r = score(exp, out, "--group", "2")
    assert r.returncode == 0, r.stderr
    md = (out / "report.md").read_text()
    assert "## Warnings of the runs" in md, md
    runs = run_files(out)
    for key in (("clip0", "none", "aruco"), ("clip0", "gauss", "aruco")):
        name, res = runs[key]
        assert any("uwpose" in w for w in res["warnings"]), res["warnings"]
        page = (out / "runs" / name.replace(".json", ".md")).read_text()
        assert "- warning: " in page and "uwpose" in page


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


def _have_distributed():
    return subprocess.run(["/usr/bin/python3", "-c", "import distributed"], capture_output=True).returncode == 0


needs_dask = pytest.mark.skipif(not _have_distributed(), reason="python3-distributed is not installed")


def dask_command(what):
    """dask-scheduler / dask-worker: the Debian scripts, or the modules under /usr/bin/python3."""
    return [shutil.which(f"dask-{what}")] if shutil.which(f"dask-{what}") else \
        ["/usr/bin/python3", "-m", f"distributed.cli.dask_{what}"]


class DaskCluster:
    """A scheduler and `workers` plain `dask-worker tcp://HOST:PORT` commands (each a nanny
    with one worker process; no PYTHONPATH, started outside the checkout) on localhost, for
    the length of a with-block."""

    def __init__(self, tmp_path, workers=2):
        self.tmp, self.n = tmp_path, workers
        self.addr = f"tcp://127.0.0.1:{free_port()}"

    def __enter__(self):
        self.logs = open(self.tmp / "dask.log", "w")
        port = self.addr.rsplit(":", 1)[1]
        self.procs = [subprocess.Popen(dask_command("scheduler") + ["--host", "127.0.0.1", "--port", port,
                                        "--dashboard-address", ":0", "--no-show"], env=ENV,
                                       stdout=self.logs, stderr=self.logs)]
        for _ in range(self.n):
            (self.tmp / "worker-cwd").mkdir(exist_ok=True)
            self.procs.append(subprocess.Popen(dask_command("worker") + [self.addr, "--nthreads", "1", "--no-dashboard",
                                                "--local-directory", str(self.tmp / "dask-work")],
                                               env=dict(WORKER_ENV, UWBENCH_CACHE=str(self.tmp / "worker-cache")),
                                               stdout=self.logs, stderr=self.logs, cwd=str(self.tmp / "worker-cwd")))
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
        assert len(run_files(remote)) == 4
        for f, res in run_files(remote).values():
            pid = res["pid"]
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
    runs = run_files(out)
    assert sorted(runs) == sorted((f"clip{k}", e, "aruco") for k in range(3) for e in ("none", "gauss"))
    for f, r in runs.values():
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
        runs = experiment.run_specs(exp, "build")
        assert len({r.key for r in runs}) == len(runs) == (113 if name == "quick" else 185)
        assert {"env1", "env2", "env3", "env4", "baiae"} <= set(exp.inputs) and exp.chapter
        # Table 5 is the Baiae input's alone: env2's site in clearer water.
        assert [g.inputs for g in exp.grids if g.name.startswith("table5")] == [["baiae"], ["baiae"]]
        assert dict(exp.inputs["baiae"].synth.properties)["turbidity"] == "0.3"
        # First test: the original and the ten enhancers, with ARUco, on every environment.
        first = next(g for g in exp.grids if g.name == "first")
        assert len(first.enhancers) == 11 and first.detectors == ["aruco"] and len(first.inputs) == 4
        for r in runs:
            assert r.synth.element().startswith("uwscenesrc environment=") and r.expected_frames == r.synth.frames


def test_findings_toml_runs_every_run_the_findings_read_on_chapter_tomls_camera_paths():
    """findings.toml, the cheap proxy of chapter.toml for issue 18's findings: every 6th frame of
    the same 60-s paths at each site's own frame rate, and exactly the runs chapter.findings reads."""
    from uwbench import chapter
    exp = experiment.load(os.path.join(ROOT, "pipelines", "experiments", "findings.toml"))
    full = experiment.load(os.path.join(ROOT, "pipelines", "experiments", "chapter.toml"))
    runs = experiment.run_specs(exp, "build")
    assert set(exp.inputs) == set(chapter.ENVS) | {chapter.BAIAE} and exp.chapter
    for name, inp in exp.inputs.items():
        props = dict(inp.synth.properties)
        ref = full.inputs[name].synth
        step = int(props["frame-step"])
        assert step == 6 and inp.synth.path_duration == ref.path_duration == "60"
        # frame k is chapter.toml's frame 6k: the same times over the whole path
        assert inp.synth.fps == ref.fps and abs(inp.synth.frames * step - ref.frames) < step
    have = {(r.input, r.enhancer, r.detector) for r in runs}
    asked = set()

    def count(i, e, d):
        asked.add((i, e, d))
        return 1

    def per_frame(i, e, d):
        asked.add((i, e, d))
        return [1, 1, 1]
    chapter.findings(count, per_frame)
    assert asked <= have, f"findings.toml lacks {sorted(asked - have)}"
    assert len(runs) == len(asked) == 92


def test_synthetic_inputs_are_the_shortened_environments(tmp_path):
    """synth:envN?seconds=S is what ./uwar synth --seconds S writes: the environment's own
    frame rate and its whole camera path in S seconds (not the first S seconds of it)."""
    p = tmp_path / "s.toml"
    p.write_text('[inputs]\na = "synth:env3?seconds=3"\nb = "synth:env2?seconds=3&path-duration=85"\n'
                 'c = "synth:env1?seconds=2&fps=25"\n'
                 '[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n')
    exp = experiment.load(str(p))
    a, b, c = exp.inputs["a"].synth, exp.inputs["b"].synth, exp.inputs["c"].synth
    assert (a.frames, a.path_duration, a.fps, a.suffix, a.width, a.height) == (72, "3", (24, 1), "mp4", 1920, 1440)
    assert (b.frames, b.path_duration, b.fps, b.suffix) == (90, "85", (30, 1), "ts")
    assert (c.frames, c.fps) == (50, (25, 1))
    assert "mpeg2enc" in b.encode and "avenc_mpeg4" in a.encode  # the chapter's codecs, as ./uwar synth


# ---------------------------------------------------------------- integrity (issue 15)

@needs_elements
def test_a_changed_preset_runs_again_and_the_report_names_the_reused_runs(tmp_path):
    """Runs are keyed by what determines them: gaussian sigma=1 -> sigma=2 re-runs the gauss
    runs (other numbers), keeps the none runs, and the report says which were reused."""
    exp = write_experiment(tmp_path, n_inputs=1, frames=4)
    out = tmp_path / "out"
    assert score(exp, out).returncode == 0
    first = run_files(out)
    exp.write_text(exp.read_text().replace("gaussian sigma=1", "gaussian sigma=2"))
    r = score(exp, out)
    assert r.returncode == 0, r.stderr
    second = run_files(out)
    assert second[("clip0", "none", "aruco")][0] == first[("clip0", "none", "aruco")][0]
    assert second[("clip0", "gauss", "aruco")][0] != first[("clip0", "gauss", "aruco")][0]
    assert "sigma=2" in second[("clip0", "gauss", "aruco")][1]["launch"]
    assert "1 reused" in r.stderr, r.stderr
    md = (out / "report.md").read_text()
    assert "1 of the done runs reused" in md and "clip0/none/aruco" in md.split("reused from an earlier")[2]


def test_run_keys_are_digests_that_do_not_collide(tmp_path):
    """'p__q' + 'r' and 'p' + 'q__r' were one key ('in__p__q__r'): 3 of 4 runs."""
    p = tmp_path / "k.toml"
    p.write_text('[inputs]\nin = "synth:env1?seconds=1"\n[enhancers]\np__q = "none"\np = "clahe"\n'
                 '[detectors]\nr = "arucodetect"\nq__r = "uwaruco"\n')
    specs = experiment.run_specs(experiment.load(str(p)), "build")
    assert len(specs) == 4 and len({s.key for s in specs}) == 4
    assert all(len(s.key) == 64 and set(s.key) <= set("0123456789abcdef") for s in specs)
    # A changed build changes every key.
    assert not {s.key for s in specs} & {s.key for s in experiment.run_specs(experiment.load(str(p)), "other")}


@needs_elements
def test_a_failed_run_is_a_mark_in_every_table_its_error_listed_and_exit_1(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    exp.write_text(exp.read_text().replace('gauss = "gaussian sigma=1"', 'gauss = "median window=4"'))
    out = tmp_path / "out"
    r = score(exp, out)
    assert r.returncode == 1
    t3 = read_csv(out / "table3_g_aruco.csv")
    assert t3[1] == ["clip0", "4", "failed"] and t3[2] == ["total", "4", "failed"]  # the cell and its total
    t1 = read_csv(out / "table1_g.csv")
    gauss_row = next(row for row in t1 if row[0] == "gauss + aruco")
    assert set(gauss_row[1:]) == {"failed"}
    none_row = next(row for row in t1 if row[0] == "none + aruco")
    assert none_row[1] == "4" and none_row[3] == "failed"
    t5 = read_csv(out / "table5_g.csv")
    assert next(row for row in t5 if row[0] == "gauss + aruco")[1:] == ["failed"] * 4
    truth = read_csv(out / "truth_g.csv")
    assert next(row for row in truth if row[1] == "gauss + aruco")[2:] == ["failed"] * 7
    md = (out / "report.md").read_text()
    assert "✗ failed" in md and "## Failed runs" in md
    failed_line = next(line for line in md.splitlines() if line.startswith("- [clip0 / gauss / aruco]"))
    assert "window" in failed_line
    # ... and on the terminal, not only in report.md (a new user with --no-progress saw "1 failed")
    term = next(line for line in r.stderr.splitlines() if line.startswith("uwbench: failed: clip0 / gauss / aruco: "))
    assert "window" in term, r.stderr


@needs_elements
def test_a_run_time_error_keeps_the_file_path(tmp_path):
    """'Resource not found.' alone lost which file: the debug line with the path is kept."""
    from uwbench import runner
    from uwbench.spec import RunSpec
    missing = tmp_path / "gone.mp4"
    spec = RunSpec(key="k", input="i", enhancer="none", detector="aruco", middle="videoconvert ! arucodetect name=det",
                   match_distance=5, source_launch=f"filesrc location={missing} ! decodebin",
                   plugin_path=os.path.join(BUILD, "plugins"), registry=ENV["GST_REGISTRY"], timeout=60)
    r = runner.run_one(spec)
    assert not r["ok"] and str(missing) in r["error"], r["error"]


@needs_elements
@pytest.mark.parametrize("what, change, words", [
    ("missing file", lambda t, d: t.replace('clip0 = "frames:shots0/f_%03d.png?fps=10"', 'clip0 = "nothere.mp4"'),
     "nothere.mp4' does not exist"),
    ("a folder", lambda t, d: (d / "afolder.mp4").mkdir() or t.replace('clip0 = "frames:shots0/f_%03d.png?fps=10"',
                                                                      'clip0 = "afolder.mp4"'), "not a regular file"),
    ("unknown element", lambda t, d: t.replace('"gaussian sigma=1"', '"gausian sigma=1"'), "uwgausian"),
    ("unknown property", lambda t, d: t.replace('"gaussian sigma=1"', '"gaussian sigmaa=1"'), "sigmaa"),
    ("not a uwar detector", lambda t, d: t.replace('"arucodetect"', '"filesink location=/tmp/x"'),
     "not a uwar element"),
    ("synth key not a property", lambda t, d: t.replace('clip0 = "frames:shots0/f_%03d.png?fps=10"',
                                                        'clip0 = "synth:env1?seconds=1&turbidty=2"'), "turbidty"),
    ("synth value does not parse", lambda t, d: t.replace('clip0 = "frames:shots0/f_%03d.png?fps=10"',
                                                          'clip0 = "synth:env1?seconds=1&turbidity=lots"'), "turbidity"),
    # Out of range: GLib keeps the default with a warning; the run scored the default under the
    # preset's name (found by a new user).
    ("enhancer value out of range", lambda t, d: t.replace('"gaussian sigma=1"', '"gaussian sigma=-3"'),
     "sigma=-3 is not a valid value for uwgaussian"),
    ("detector value out of range", lambda t, d: t.replace('"arucodetect"', '"uwaruco threshold-constant=999"'),
     "threshold-constant=999 is not a valid value for uwaruco (it reads back as 4.0, range -255 to 255)"),
    ("a property set twice", lambda t, d: t.replace('"gaussian sigma=1"', '"gaussian sigma=1 sigma=2"'),
     "sigma set more than once"),
    # A gap in a frames: input: multifilesrc stops there, the later frames were left out
    # silently (found by a new user: f_0003 dropped, "1 of 1 runs done").
    ("a gap in the frames", lambda t, d: ((d / "shots0" / "f_001.png").rename(d / "shots0" / "f_002.png"), t)[1],
     "shots0/f_001.png') is missing but 1 later frame(s) exist ("),
])
def test_inputs_and_presets_are_checked_before_any_run(tmp_path, what, change, words):
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    exp.write_text(change(exp.read_text(), tmp_path))
    out = tmp_path / "out"
    r = score(exp, out)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "Warning:" not in r.stderr, r.stderr  # GLib's own, printed before the message
    assert not os.path.exists(out / "runs") or not os.listdir(out / "runs"), "a run was launched"


@needs_elements
@pytest.mark.parametrize("args, words", [
    (["--cache", "/proc/uwbench-cache"], "--cache /proc/uwbench-cache: cannot write there"),
    (["--scheduler", "foo"], "--scheduler foo: not a scheduler address"),
])
def test_a_cache_or_scheduler_that_cannot_work_is_refused_before_any_run(tmp_path, args, words):
    """Found by a new user: a bad --scheduler ended in a Python traceback, an unwritable --cache
    in every synthetic run failed (exit 1)."""
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    exp.write_text(exp.read_text().replace('clip0 = "frames:shots0/f_%03d.png?fps=10"',
                                           'clip0 = "synth:env4?seconds=1"'))
    out = tmp_path / "out"
    r = score(exp, out, *args)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not os.path.exists(out / "runs") or not os.listdir(out / "runs"), "a run was launched"


# ---------------------------------------------------------------- issue 20: names, truth, --out, files

@pytest.mark.parametrize("text, words", [
    ('[inputs]\n"../../escaped" = "synth:env1"\n', "input name '../../escaped'"),
    ('[inputs]\n"dive/3" = "synth:env1"\n', "input name 'dive/3'"),
    ('[experiment]\nname = "/abs"\n[inputs]\na = "synth:env1"\n', "experiment name '/abs'"),
    ('[inputs]\na = "synth:env1?seconds=1&x ! filesink location=/tmp/esc.ts ! fakesrc x=1"\n',
     "is not a uwscenesrc property name"),
    ('[inputs]\na = "synth:env1?seconds=1&noise=1 ! filesink location=/tmp/x"\n', "may hold only"),
    ('[inputs]\na = "synth:env1?num-buffers=5"\n', "set by the scorer"),
])
def test_names_and_synth_queries_that_could_escape_are_refused(tmp_path, text, words):
    p = tmp_path / "n.toml"
    p.write_text(text + '[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n')
    with pytest.raises(experiment.ExperimentError) as e:
        experiment.load(str(p))
    assert words in str(e.value)


@needs_elements
def test_nothing_is_written_outside_out(tmp_path):
    """A real scoring run writes under --out (and the render cache it is given) only."""
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    before = set(os.listdir(tmp_path)) | {"out", "cache"}
    r = score(exp, tmp_path / "out", "--cache", str(tmp_path / "cache"))
    assert r.returncode == 0, r.stderr
    assert set(os.listdir(tmp_path)) <= before


@needs_elements
@pytest.mark.parametrize("bad, words", [
    (lambda lines: lines[:3] + [lines[2]] + lines[3:], "line 4: not a truth record (frame 2 again (first on line 3))"),
    (lambda lines: lines[:1] + ['{"frame": 1, "markers": [], "note": "\xff"}'] + lines[2:], "line 2: not a truth record (not UTF-8"),
])
def test_bad_truth_files_stop_the_scorer_before_any_run(tmp_path, bad, words):
    exp = write_experiment(tmp_path, n_inputs=1, frames=4)
    truth = tmp_path / "shots0" / "truth.jsonl"
    lines = bad(truth.read_text().splitlines())
    truth.write_bytes("\n".join(lines).encode("utf-8").replace("\xff".encode("utf-8"), b"\xff") + b"\n")
    out = tmp_path / "out"
    r = score(exp, out)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and str(truth) in r.stderr, r.stderr
    assert not os.listdir(out / "runs")


@needs_elements
def test_truth_of_frames_never_decoded_counts_as_misses(tmp_path):
    """Truth for 8 frames, a video of 4: recall 0.5, not 1.0."""
    exp = write_experiment(tmp_path, n_inputs=1, frames=8)
    for k in range(4, 8):
        os.remove(tmp_path / "shots0" / f"f_{k:03d}.png")
    r = score(exp, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    row = {r[1]: r for r in read_csv(tmp_path / "out" / "truth_g.csv")[1:]}["none + aruco"]
    assert row[2:6] == ["4", "8", "0", "8"] and float(row[6]) == 0.5


def test_an_unwritable_out_is_exit_2_with_a_message(tmp_path):
    exp = tmp_path / "e.toml"
    exp.write_text('[inputs]\na = "synth:env1?seconds=1"\n[enhancers]\nnone = "none"\n[detectors]\nd = "arucodetect"\n')
    (tmp_path / "file").write_text("x")
    r = score(exp, tmp_path / "file" / "out")
    assert r.returncode == 2 and "cannot write there" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_reports_follow_symlinks_write_devices_through_and_refuse_fifos(tmp_path):
    from uwbench import files
    target = tmp_path / "elsewhere.md"
    target.write_text("old")
    link = tmp_path / "report.md"
    link.symlink_to(target)
    files.write_text(str(link), "new")
    assert link.is_symlink() and target.read_text() == "new"
    regular = tmp_path / "plain.csv"
    files.write_text(str(regular), "a")
    files.write_text(str(regular), "b")
    assert regular.read_text() == "b" and not [p for p in os.listdir(tmp_path) if ".tmp." in p]
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="not a regular file"):
        files.write_text(str(fifo), "x")
    if os.geteuid() == 0:
        null = tmp_path / "null"
        os.mknod(null, 0o666 | __import__("stat").S_IFCHR, os.makedev(1, 3))
        files.write_text(str(null), "through")
        assert __import__("stat").S_ISCHR(os.stat(null).st_mode), "the device node was replaced"


@needs_elements
def test_a_truncated_run_is_failed_and_runs_again(tmp_path):
    """SIGINT to one run's gst-launch (-e turns it into EOS) after a few of its 600 frames: the
    summary says complete, but the run delivered fewer frames than its input has, so it is
    failed, and the next start runs it again."""
    from uwbench import runner
    from uwbench.spec import RunSpec
    spec = RunSpec(key="t" * 64, input="live", enhancer="none", detector="aruco",
                   middle="videoconvert ! arucodetect name=det", match_distance=5,
                   source_launch="videotestsrc is-live=true num-buffers=600 ! video/x-raw,width=160,height=120,"
                                 "framerate=60/1", expected_frames=600,
                   plugin_path=os.path.join(BUILD, "plugins"), registry=ENV["GST_REGISTRY"], timeout=60)
    stop = __import__("threading").Event()

    def interrupt():  # once the pipeline streams (its threads are up), a moment later
        while not stop.is_set():
            for pid, parent in gst_launch_children().items():
                if parent == os.getpid():
                    while not stop.is_set():
                        with open(f"/proc/{pid}/status") as f:
                            threads = int(next(l for l in f if l.startswith("Threads:")).split()[1])
                        if threads >= 3:
                            time.sleep(0.5)
                            os.kill(pid, signal.SIGINT)
                            return
                        time.sleep(0.005)
            time.sleep(0.01)
    t = __import__("threading").Thread(target=interrupt)
    t.start()
    runs = tmp_path / "runs"
    done, failures, _ = runner.execute([spec], str(runs), jobs=1, progress=False)
    stop.set()
    t.join()
    assert not done and "incomplete" in failures[spec.key]["error"], failures
    assert failures[spec.key]["frames_seen"] < 600
    done, failures, reused = runner.execute([spec], str(runs), jobs=1, progress=False)
    assert spec.key in done and not reused and len(done[spec.key]["frames"]) == 600


# ---------------------------------------------------------------- reproducibility, speed

@needs_elements
def test_the_report_states_its_provenance_and_links_each_cell_to_its_run(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    out = tmp_path / "out"
    assert score(exp, out, "--jobs", "2").returncode == 0
    md = (out / "report.md").read_text()
    for words in ("GStreamer: 1.", "OpenCV: 4.", "libapriltag: ", "Python: 3.", "CPU: ", "--jobs: 2",
                  "scheduler: local", "date: 20", "wall time: ", "experiment digest: sha256 ", "commit "):
        assert words in md, words
    name, r = run_files(out)[("clip0", "gauss", "aruco")]
    link = f"](runs/{r['key']}.md)"
    assert link in md
    page = (out / "runs" / f"{r['key']}.md").read_text()
    assert "uwgaussian name=enh0 sigma=1" in page and "gst-launch-1.0" in page
    assert "thread CPU time" in md and "Contention: --jobs 2" in md


@needs_elements
def test_timing_mode_runs_the_table5_grids_alone(tmp_path):
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    exp.write_text(exp.read_text().replace('name = "g"\n', 'name = "g"\ntables = ["table1", "table3"]\n') +
                   '\n[[grid]]\nname = "t5"\nenhancers = ["none"]\ntables = ["table5"]\n')
    out = tmp_path / "out"
    r = score(exp, out, "--timing", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    runs = run_files(out)
    assert sorted(runs) == [("clip0", "none", "aruco")]
    assert runs[("clip0", "none", "aruco")][1]["concurrency"] == 1
    assert sorted(p for p in os.listdir(out) if p.endswith(".csv")) == ["table5_t5.csv"]
    md = (out / "report.md").read_text()
    assert "mode: timing" in md and "one run at a time" in md


@needs_elements
@pytest.mark.skipif(not have("uwscenesrc", "avenc_mpeg4", "mp4mux"), reason="uwscenesrc or the MPEG-4 encoder is absent")
def test_a_synthetic_input_is_rendered_once_and_decoded_by_every_run(tmp_path):
    exp = tmp_path / "s.toml"
    exp.write_text('[inputs]\ns = "synth:env1?seconds=0.1"\n[enhancers]\nnone = "none"\ngauss = "gaussian sigma=1"\n'
                   '[detectors]\naruco = "arucodetect"\n')
    cache = tmp_path / "cache"
    r = score(exp, tmp_path / "a", "--cache", str(cache), "--jobs", "2")
    assert r.returncode == 0, r.stderr
    videos = [p for p in os.listdir(cache) if p.endswith(".mp4")]
    assert len(videos) == 1 and not [p for p in os.listdir(cache) if ".part." in p]
    with open(cache / videos[0], "rb") as f:
        assert f.read(12)[4:8] == b"ftyp"   # the chapter's MP4, as ./uwar synth writes it
    for _, res in run_files(tmp_path / "a").values():
        assert str(cache / videos[0]) in res["launch"] and "uwscenesrc" not in res["launch"]
        assert len(res["frames"]) == 3 and res["lost_truth"] == []
    assert "rendered here: s " in (tmp_path / "a" / "report.md").read_text()
    # A later invocation (another --out) renders nothing.
    r = score(exp, tmp_path / "b", "--cache", str(cache))
    assert r.returncode == 0, r.stderr
    assert "rendered here: nothing (cached)" in (tmp_path / "b" / "report.md").read_text()
    assert numbers(tmp_path / "a").keys() == numbers(tmp_path / "b").keys()
    # A cached video cut short (a disk problem, an edit) is rendered again, not reused by runs
    # that then fail one after another in every later invocation (found by a new user).
    with open(cache / videos[0], "r+b") as f:
        f.truncate(1000)
    r = score(exp, tmp_path / "c", "--cache", str(cache))
    assert r.returncode == 0, r.stderr
    assert "rendered here: s " in (tmp_path / "c" / "report.md").read_text()
    same = lambda out: {k: v for k, v in numbers(out).items() if not k.startswith("table5")}  # times differ
    assert same(tmp_path / "a") == same(tmp_path / "c")


def test_the_track_experiment_compares_uwtrack_the_filters_and_the_acquisition_on_and_off_per_site():
    exp = experiment.load(os.path.join(ROOT, "pipelines", "experiments", "track.toml"))
    runs = experiment.run_specs(exp, "build")
    assert len(runs) == 18 and len({r.key for r in runs}) == 18
    for r in runs:
        # Not rendered: uwscenesrc feeds the run (its truth in the buffers), the detector then
        # the elements after it, the first named det.
        assert r.synth is None and r.source_launch.startswith(f"uwscenesrc environment={r.input} ")
        assert r.detect.startswith("uwaruco name=det ! ") and r.detect.count("uwpose calibration=from-truth") == 1
        assert ("uwtrack" in r.detect) == (r.detector.split("_")[0] in ("track", "filter", "kalman", "acquire"))
        assert ("filter=one-euro" in r.detect) == r.detector.startswith("filter")
        assert ("filter=kalman" in r.detect) == ("kalman" in r.detector)
        assert ("acquire=DICT_6X6_50" in r.detect) == r.detector.startswith("acquire")
        assert {"uwaruco", "uwpose", "uwcountsink"} <= set(r.needs)
    assert {r.detector for r in runs if r.input == "env2"} >= {"kalman_baiae", "acquire_baiae", "acquire_kalman_baiae"}
    assert {r.detector for r in runs if r.input == "env4"} >= {"kalman_sheet"}


@needs_elements
def test_a_detector_followed_by_uwtrack_and_uwpose_on_live_frames_gets_an_ar_table(tmp_path):
    exp = tmp_path / "t.toml"
    exp.write_text('[inputs]\ns = "synth:env4?seconds=0.2&encode=none"\n[enhancers]\nnone = "none"\n'
                   '[detectors]\nplain = "uwaruco ! uwpose calibration=from-truth board=sheet marker-length=0.15"\n'
                   'track = "uwaruco ! uwtrack board=sheet ! uwpose calibration=from-truth board=sheet '
                   'marker-length=0.15"\n')
    cache = tmp_path / "cache"
    r = score(exp, tmp_path / "a", "--cache", str(cache), "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert not cache.exists() or not [p for p in os.listdir(cache) if p.endswith(".mp4")], "nothing rendered"
    runs = run_files(tmp_path / "a")
    assert sorted(runs) == [("s", "none", "plain"), ("s", "none", "track")]
    for (_, _, d), (_, res) in runs.items():
        assert "uwscenesrc environment=env4" in res["launch"] and ("uwtrack" in res["launch"]) == (d == "track")
        assert len(res["frames"]) == 6 and all("truth" in f for f in res["frames"])
    rows = read_csv(tmp_path / "a" / "ar_all.csv")
    assert rows[0][:2] == ["input", "pipeline"] and "ar_availability" in rows[0]
    assert sorted(row[1] for row in rows[1:]) == ["none + plain", "none + track"]
    col = rows[0].index("ar_frames")
    assert all(row[col].endswith("/6") for row in rows[1:])


def test_a_detector_preset_is_a_detector_and_uwar_elements_after_it_and_encode_is_none_or_chapter(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text('[inputs]\na = "synth:env1?seconds=1&encode=none"\nb = "synth:env1?seconds=1"\n'
                 '[enhancers]\nnone = "none"\n[detectors]\nd = "uwaruco ! uwtrack board=sheet"\n')
    exp = experiment.load(str(p))
    assert exp.inputs["a"].synth.live and not exp.inputs["b"].synth.live
    assert experiment.chain_and_detector(exp, "none", "d")[1] == "uwaruco name=det ! uwtrack board=sheet"
    assert experiment.element_steps(exp, "none", "d") == ["uwaruco", "uwtrack board=sheet"]
    for bad in ('d = "uwaruco ! uwtrack sheet"', 'd = "uwaruco !"'):
        p.write_text('[inputs]\na = "synth:env1?seconds=1"\n[enhancers]\nnone = "none"\n[detectors]\n' + bad + "\n")
        with pytest.raises(experiment.ExperimentError, match="one element with its properties"):
            experiment.load(str(p))
    p.write_text('[inputs]\na = "synth:env1?seconds=1&encode=raw"\n[enhancers]\nnone = "none"\n'
                 '[detectors]\nd = "uwaruco"\n')
    with pytest.raises(experiment.ExperimentError, match="encode must be"):
        experiment.load(str(p))


@needs_elements
def test_two_scorers_sharing_a_cache_render_an_input_once_and_score_the_same_numbers(tmp_path):
    """Started together on one --cache: one renders, the other waits on the input's lock and
    decodes the same file (last session's note said two runs both rendered env2; not seen)."""
    exp = tmp_path / "s.toml"
    exp.write_text('[inputs]\ns = "synth:env4?seconds=0.5"\n[enhancers]\nnone = "none"\n'
                   '[detectors]\naruco = "arucodetect"\n')
    cache = tmp_path / "cache"
    procs = [score(exp, tmp_path / out, "--cache", str(cache), wait=False) for out in ("a", "b")]
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    reports = [(tmp_path / out / "report.md").read_text() for out in ("a", "b")]
    assert sum("rendered here: nothing (cached)" in r for r in reports) == 1, reports
    assert len([p for p in os.listdir(cache) if p.endswith(".mp4")]) == 1
    assert not [p for p in os.listdir(cache) if ".part." in p]
    counts = [{name: text if not name.startswith("table5") else
               [line.rsplit(",", 1)[0] for line in text.splitlines()]  # its last column: CPU time
               for name, text in numbers(tmp_path / out).items()} for out in ("a", "b")]
    assert counts[0] == counts[1]


# ---------------------------------------------------------------- the chapter beside ours

def chapter_results(change=None, fail=None):
    """Runs whose counts are the chapter's own Tables 3 and 4 (and some Table 5 detectors)."""
    from uwbench import chapter
    res = {}
    marker = {"family": "D", "id": 0, "corners": [0] * 8}

    def add(i, e, d, markers, ms):
        fr = [{"frame": 0, "markers": [marker] * markers, "times_us": {"det": int(ms * 1000)}}]
        res[f"{i}/{e}/{d}"] = result(fr)
    for d, table in (("aruco", chapter.TABLE3), ("apriltag", chapter.TABLE4)):
        for e, counts in table.items():
            for k, i in enumerate(chapter.ENVS):
                add(i, e, d, counts[k], chapter.TABLE5.get((e, d), (0, 50.0))[1])
    for i in chapter.ENVS:
        add(i, "original", "uwaruco", 5000, 62.9)
        add(i, "original", "aruco3", 3000, 2.4)
    # The Baiae input: the chapter's Table 5.
    for (e, d), (markers, ms) in chapter.TABLE5.items():
        add(chapter.BAIAE, e, d, markers, ms)
    if change:
        change(res)
    out = keyed(res)
    failures = {}
    for k, r in list(out.items()):
        if f"{r['input']}/{r['enhancer']}/{r['detector']}" == fail:
            failures[k] = dict(r, ok=False, error="boom")
            del out[k]
    return out, failures


def chapter_experiment(tmp_path):
    exp = experiment.load(os.path.join(ROOT, "pipelines", "experiments", "quick.toml"))
    return exp


def test_the_chapter_side_by_side_and_its_findings_on_its_own_numbers():
    exp = chapter_experiment(None)
    results, failures = chapter_results()
    tables, finds = report.chapter_tables(exp, results, failures)
    by = {t.name: t for t in tables}
    t3 = by["chapter_aruco"]
    for row in t3.rows:   # ours == chapter in every environment
        for k in range(4):
            assert row[1 + 2 * k] == pytest.approx(row[2 + 2 * k]), row
    assert t3.rows[1][3] == pytest.approx(3904 / 512)
    verdicts = [v for _, _, v, _ in finds]
    assert [n for n, _, _, _ in finds] == list(range(1, 11))
    # One frame a run: finding 10 (over time) cannot be told; the other nine hold on the chapter's numbers.
    assert verdicts == ["held"] * 9 + ["cannot tell"], finds


def env1_over_time(gain_far, gain_near, frames=9):
    """env1 runs of `frames` frames: the original finds 2 markers a frame in the first third and 6 in
    the rest; every Figure 3 enhancer adds gain_far markers a frame in the first third, gain_near in the last."""
    from uwbench import chapter
    marker = {"family": "D", "id": 0, "corners": [0] * 8}
    k = frames // 3

    def run(extra_far, extra_near):
        fr = []
        for n in range(frames):
            m = (2 + extra_far) if n < k else (6 + extra_near) if n >= frames - k else 6
            fr.append({"frame": n, "markers": [marker] * m, "times_us": {}})
        return result(fr)
    res = {"env1/original/aruco": run(0, 0)}
    for e in chapter.FIGURE3:
        res[f"env1/{e}/aruco"] = run(gain_far, gain_near)
    return keyed(res)


def test_finding_ten_holds_when_enhancers_gain_far_and_converge_near_and_not_otherwise():
    from uwbench import chapter
    exp = chapter_experiment(None)
    verdict = lambda results: {n: v for n, _, v, _ in report.chapter_tables(exp, results, {})[1]}[10]
    assert verdict(env1_over_time(2, 0)) == "held"
    assert verdict(env1_over_time(0, 2)) == "not held"       # gains near, not far
    assert verdict(env1_over_time(3, 1)) == "not held"       # +1 of 6 a frame near: not converged (> 10 %)
    assert len(chapter.FIGURE3) == 10


def test_scene_findings_and_the_report_mark_the_findings_with_the_same_code(tmp_path):
    """pipelines/scene_findings.py (the calibration's table) and the scorer's report agree, finding by
    finding, on the same runs: one implementation (uwbench.chapter.findings)."""
    import scene_findings
    exp = chapter_experiment(None)
    results, failures = chapter_results()
    runs = tmp_path / "runs"
    runs.mkdir()
    for k, r in results.items():
        (runs / f"{k}.json").write_text(json.dumps(r))
    found, per_frame, _ = scene_findings.from_scorer(str(tmp_path))
    ours = scene_findings.findings(found, per_frame)
    assert ours == report.chapter_tables(exp, results, failures)[1]
    # Thresholds exactly as issue 18 states them: ARUco at 15 % of AprilTag in env2 is not < 15 %.
    def at_15_percent(res):
        res["env2/original/aruco"] = result([{"frame": 0, "markers": [{"family": "D", "id": 0, "corners": [0] * 8}]
                                              * round(0.15 * 6884 + 1), "times_us": {}}])
    results, failures = chapter_results(change=at_15_percent)
    assert report.chapter_tables(exp, results, failures)[1][0][2] == "not held"


def test_a_finding_not_held_and_one_that_cannot_be_told():
    exp = chapter_experiment(None)

    def worse_mbwb(res):   # MBUWWB 3/97 below WB 3/97 in env3
        res["env3/mbwb3_97/aruco"] = result([{"frame": 0, "markers": [], "times_us": {}}])
    results, failures = chapter_results(change=worse_mbwb, fail="env2/clahe6/apriltag")
    tables, finds = report.chapter_tables(exp, results, failures)
    v = {n: verdict for n, _, verdict, _ in finds}
    assert v[6] == "not held"      # MBUWWB 3/97 >= WB 3/97 (ARUco) in every environment
    assert v[8] == "cannot tell"   # CLAHE 6 lowers AprilTag's count in every environment
    t4 = {t.name: t for t in tables}["chapter_apriltag"]
    assert t4.rows[3][3] is report.FAILED   # CLAHE 6, env2 ours


@needs_elements
def test_the_package_installs_with_pip_and_runs_as_uwbench(tmp_path):
    """pipelines/ is a pip-installable project: a venv with Debian's site packages, no network."""
    venv = tmp_path / "venv"
    assert subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(venv)]).returncode == 0
    # A copy: pip builds in the source folder, which is the checkout's otherwise.
    shutil.copytree(os.path.join(ROOT, "pipelines"), tmp_path / "src", ignore=shutil.ignore_patterns(
        "__pycache__", "*.egg-info", "build"))
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--no-build-isolation", "--no-index",
                          str(tmp_path / "src")], capture_output=True, text=True, timeout=300,
                         env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert pip.returncode == 0, pip.stdout + pip.stderr
    exp = write_experiment(tmp_path, n_inputs=1, frames=2)
    env = {k: v for k, v in ENV.items() if k != "PYTHONPATH"}
    r = subprocess.run([str(venv / "bin" / "uwbench"), str(exp), "--out", str(tmp_path / "out"), "--no-progress"],
                       env=env, capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "table3_g_aruco.csv").exists()
    which = subprocess.run([str(venv / "bin" / "python"), "-c", "import uwbench; print(uwbench.__file__)"], env=env,
                           capture_output=True, text=True, cwd=str(tmp_path))
    assert str(venv) in which.stdout


def test_the_calibration_harness_renders_the_baiae_input_as_the_scorers_experiments_define_it():
    """scene_calibrate.py renders chapter.BAIAE (finding 9, Table 5) with the settings quick.toml and
    findings.toml give it, and runs Table 5's detectors on it, so its finding 9 is told, not 'cannot tell'."""
    import urllib.parse
    import scene_calibrate
    from uwbench import chapter
    try:
        import tomllib
    except ImportError:
        import tomli as tomllib
    site, props = scene_calibrate.site_of(chapter.BAIAE)
    for name in ("quick.toml", "findings.toml"):
        exp = tomllib.load(open(os.path.join(ROOT, "pipelines", "experiments", name), "rb"))
        src = urllib.parse.urlsplit(exp["inputs"][chapter.BAIAE])
        assert src.path == site, name
        query = dict(urllib.parse.parse_qsl(src.query))
        want = dict(kv.split("=", 1) for kv in props.split())
        assert {k: query[k] for k in want} == want, name
    runs = scene_calibrate.plan(list(scene_calibrate.SITES) + [chapter.BAIAE])
    assert {(x, d) for e, x, d in runs if e == chapter.BAIAE} == set(scene_calibrate.TABLE5)
    assert ("original", "apriltag") in scene_calibrate.TABLE5 and ("mbwb3_97", "aruco") in scene_calibrate.TABLE5
    # Finding 9 reads only those runs: with every run present it is told.
    found = {k: 100 for k in runs}
    found[(chapter.BAIAE, "original", "uwaruco")] = 99
    found[(chapter.BAIAE, "original", "aruco3")] = 50
    found[(chapter.BAIAE, "mbwb3_97", "aruco")] = 120
    rows = scene_findings_rows(found)
    assert rows[9] == "held"


def scene_findings_rows(found):
    import scene_findings
    rows = scene_findings.findings(lambda e, x, d: found[(e, x, d)], lambda e, x, d: [found[(e, x, d)]])
    return {n: verdict for n, _, verdict, _ in rows}
