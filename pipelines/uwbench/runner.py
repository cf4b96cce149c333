"""Running the runs: one gst-launch-1.0 per run, on a local pool or a Dask cluster. Synthetic
inputs are rendered once (render cache, keyed by every uwscenesrc property and the build)
and decoded by every run. Results are written by the client, keyed by digest, so an
interrupted scorer resumes and a changed run re-runs."""
import ctypes
import fcntl
import json
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

from uwbench import files
from uwbench.experiment import digest
from uwbench.match import load_truth, match_frame

LAUNCH = "gst-launch-1.0"
LOG_LIMIT = 20000  # characters of a run's log kept
RENDER_CPU = {}    # render key -> CPU seconds of the renders this process made


def _die_with_parent():
    # A scorer killed mid-run takes its gst-launch children with it (Linux).
    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _gst_env(spec):
    env = dict(os.environ)
    plugin_path = os.environ.get("UWAR_PLUGIN_PATH") or spec.plugin_path
    if plugin_path:
        env["GST_PLUGIN_PATH"] = plugin_path
    if spec.registry and "GST_REGISTRY" not in os.environ and os.path.isdir(os.path.dirname(spec.registry)):
        env["GST_REGISTRY"] = spec.registry
    env.update(spec.env)
    return env


def default_cache_dir():
    return os.environ.get("UWBENCH_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "uwbench")


def render_key(src):
    """The render cache's key: every uwscenesrc property, the codec and size, the build."""
    return digest({"every_property": [list(p) for p in src.every_property], "element": src.element(),
                   "encode": src.encode, "size": [src.width, src.height], "fps": list(src.fps),
                   "build": src.build})


def _package_path():
    """The folder (or zip) that holds the uwbench package: a render subprocess imports it."""
    import uwbench
    return os.path.dirname(os.path.dirname(os.path.abspath(uwbench.__file__)))


def ensure_rendered(src, cache_dir, env, timeout=3600):
    """The rendered video and truth of a synthetic input in cache_dir, rendering them if
    needed (once: concurrent callers wait on a lock). Returns (video, truth, seconds
    spent rendering here, 0 when cached). Raises RuntimeError when rendering fails."""
    from uwbench.scenes import pipeline
    os.makedirs(cache_dir, exist_ok=True)
    key = render_key(src)
    base = os.path.join(cache_dir, key[:32])
    video, truth, meta = f"{base}.{src.suffix}", f"{base}.truth.jsonl", f"{base}.json"
    with open(f"{base}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(meta) and os.path.isfile(video) and os.path.isfile(truth):
            return video, truth, 0.0
        t0 = time.time()
        tmp_video, tmp_truth = f"{base}.part.{src.suffix}", f"{base}.part.truth.jsonl"
        desc = pipeline(src.env, src.fps, src.frames, src.path_duration, src.encode, src.width, src.height,
                        tmp_video, tmp_truth, props=src.properties)
        cpu_out = f"{base}.part.cpu"
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as job:
            json.dump({"pipeline": desc, "fps": list(src.fps), "cpu_out": cpu_out}, job)
        penv = dict(env)
        penv["PYTHONPATH"] = _package_path() + (os.pathsep + penv["PYTHONPATH"] if penv.get("PYTHONPATH") else "")
        try:
            proc = subprocess.run([sys.executable, "-m", "uwbench.scenes", job.name], env=penv, capture_output=True,
                                  text=True, timeout=timeout, preexec_fn=_die_with_parent)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"rendering {src.element()} timed out after {timeout} s") from None
        finally:
            os.unlink(job.name)
        if proc.returncode != 0:
            raise RuntimeError(f"rendering '{desc}' failed ({proc.returncode}): {(proc.stderr or proc.stdout)[-800:]}")
        with open(tmp_truth, "rb") as f:
            lines = sum(1 for line in f if line.strip())
        if lines != src.frames:
            raise RuntimeError(f"rendering '{desc}' wrote truth for {lines} of {src.frames} frames")
        os.replace(tmp_video, video)
        os.replace(tmp_truth, truth)
        seconds = round(time.time() - t0, 3)
        try:
            with open(cpu_out) as f:
                cpu = round(float(json.load(f)), 3)
            os.unlink(cpu_out)
        except (OSError, ValueError):
            cpu = None
        files.write_text(meta, json.dumps({"pipeline": desc.replace(".part.", "."), "frames": src.frames,
                                           "seconds": seconds, "cpu_seconds": cpu}))
        RENDER_CPU[key] = cpu or 0.0
        return video, truth, seconds


def _errors(text):
    """gst-launch's error lines, each with its debug info (which names the file: 'No such
    file "/x.mp4"'), without the source-code location."""
    out, lines = [], text.splitlines()
    for n, line in enumerate(lines):
        if "ERROR" in line or "erroneous" in line:
            msg = line.strip()
            if n + 1 < len(lines) and lines[n + 1].startswith("Additional debug info"):
                debug = []
                for more in lines[n + 2:]:
                    if not more.strip() or more.startswith(("ERROR", "WARNING", "Setting ", "Execution ", "Freeing ",
                                                            "Got ", "Redistribute ", "Interrupt")):
                        break
                    debug.append(more.strip())
                detail = debug[1:] if len(debug) > 1 else debug  # debug[0]: file.c(line): function (): element
                if detail:
                    msg += " (" + " ".join(detail)[-400:] + ")"
            if msg not in out:
                out.append(msg)
    return out


def score_truth(frames, truth, max_distance):
    """Matches each frame's detections to truth by uwcountsink's rules; truth of frames
    that never reached the sink counts as misses (returned as a list of those frames)."""
    seen = set()
    for f in frames:
        f["truth"] = match_frame(truth.get(f["frame"], []), f["markers"], max_distance)
        seen.add(f["frame"])
    lost = []
    for n in sorted(set(truth) - seen):
        if truth[n]:
            lost.append({"frame": n, "truth": match_frame(truth[n], [], max_distance)})
    return lost


def run_one(spec):
    """Runs one pipeline; returns the result as a dict (never raises), on the process that
    runs it (a worker has only what the spec holds and the uwbench package shipped)."""
    t0 = time.time()
    result = {"key": spec.key, "ok": False, "input": spec.input, "enhancer": spec.enhancer,
              "detector": spec.detector, "host": os.uname().nodename, "pid": os.getpid(),
              "loadavg": [round(x, 2) for x in os.getloadavg()], "render_seconds": 0.0}
    env = _gst_env(spec)
    truth = None
    source = spec.source_launch
    if spec.synth is not None:
        try:
            video, truth_path, secs = ensure_rendered(spec.synth, spec.cache_dir or default_cache_dir(), env,
                                                      spec.timeout)
        except (RuntimeError, OSError) as e:
            result["error"] = f"render: {e}"
            return result
        result["render_seconds"] = secs
        source = f"filesrc location={shlex.quote(video)} ! decodebin"
        truth = load_truth(truth_path)
    t_run = time.time()
    with tempfile.TemporaryDirectory(prefix="uwbench-") as tmp:
        frames_path, summary_path = os.path.join(tmp, "frames.jsonl"), os.path.join(tmp, "summary.json")
        desc = (f"{source} ! {spec.middle} ! uwcountsink location={shlex.quote(frames_path)} "
                f"summary-location={shlex.quote(summary_path)} match-distance={spec.match_distance}")
        result["launch"] = f"{LAUNCH} -q -e {desc}"
        try:
            proc = subprocess.run([LAUNCH, "-q", "-e"] + shlex.split(desc), env=env, capture_output=True,
                                  text=True, errors="replace", timeout=spec.timeout, preexec_fn=_die_with_parent)
        except subprocess.TimeoutExpired:
            result["error"] = f"timed out after {spec.timeout} s"
            return result
        except OSError as e:
            result["error"] = f"cannot run {LAUNCH}: {e}"
            return result
        result["seconds"] = round(time.time() - t_run, 3)
        result["log"] = (proc.stderr + proc.stdout)[-LOG_LIMIT:]
        result["exit_code"] = proc.returncode
        errors = _errors(proc.stderr + proc.stdout)
        if proc.returncode != 0 or errors:
            result["error"] = "; ".join(errors[:3]) or (proc.stderr.strip()[-500:] or f"exit code {proc.returncode}")
            return result
        try:
            with open(summary_path) as f:
                summary = json.load(f)
            with open(frames_path) as f:
                frames = [json.loads(line) for line in f if line.strip()]
        except (OSError, ValueError) as e:
            result["error"] = f"no readable result: {e}"
            return result
    if not summary.get("complete"):
        result["error"] = "the pipeline stopped before the end of the stream"
        return result
    n = len(frames)
    if spec.expected_frames is not None and not (
            spec.expected_frames - spec.frame_tolerance <= n <= spec.expected_frames + spec.frame_tolerance):
        result["error"] = (f"incomplete: {n} of {spec.expected_frames} frames reached the sink "
                           f"(the stream ended early: interrupted, or frames lost)")
        result["frames_seen"] = n
        return result
    if truth is not None:
        result["lost_truth"] = score_truth(frames, truth, spec.match_distance)
    result.update(ok=True, summary=summary, frames=frames, wall_seconds=round(time.time() - t0, 3))
    return result


def load_done(runs_dir, keys):
    """Results already written: only complete, parseable ones whose key is theirs."""
    done = {}
    for key in keys:
        try:
            with open(os.path.join(runs_dir, key + ".json")) as f:
                r = json.load(f)
        except (OSError, ValueError):
            continue
        if r.get("ok") and r.get("key") == key:
            done[key] = r
    return done


def package_zip(dest_dir):
    """A zip of the uwbench package, for Client.upload_file: Dask workers import it from there."""
    import zipfile
    pkg = os.path.join(_package_path(), "uwbench")
    path = os.path.join(dest_dir, "uwbench.zip")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(os.listdir(pkg)):
            if name.endswith(".py"):
                z.write(os.path.join(pkg, name), f"uwbench/{name}")
    return path


class _Concurrency:
    """How many runs are going at once (stated beside Table 5's times)."""

    def __init__(self):
        self.n, self.peak, self.lock = 0, 0, threading.Lock()

    def __enter__(self):
        with self.lock:
            self.n += 1
            self.peak = max(self.peak, self.n)
            return self.n

    def __exit__(self, *exc):
        with self.lock:
            self.n -= 1


def execute(specs, runs_dir, jobs=None, scheduler=None, progress=True, write_run=None, first=()):
    """Runs what is not done yet; returns (results by key, failures by key, reused keys).
    first: (input name, callable) pairs (local only) that go into the same pool before the runs: the renders,
    so that runs of an input already rendered use a core while a slow input still renders
    (the runs of the inputs in `first`'s order come after them)."""
    os.makedirs(runs_dir, exist_ok=True)
    done = load_done(runs_dir, [s.key for s in specs])
    reused = set(done)
    todo = [s for s in specs if s.key not in done]
    failures = {}
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), initial=len(done), unit="run", desc="uwbench", dynamic_ncols=True)

    def finish(r):
        key = r["key"]
        failed_path = os.path.join(runs_dir, key + ".failed.json")
        if r.get("ok"):
            files.write_text(os.path.join(runs_dir, key + ".json"), json.dumps(r), fsync=True)
            done[key] = r
            if os.path.exists(failed_path):
                os.remove(failed_path)
        else:
            # Kept apart from results: reported now, retried on the next start.
            files.write_text(failed_path, json.dumps(r))
            failures[key] = r
        if write_run:
            write_run(r)
        if bar:
            bar.update(1)
            if not r.get("ok"):
                bar.write(f"uwbench: run {r.get('input')}/{r.get('enhancer')}/{r.get('detector')} failed: "
                          f"{r.get('error')}")

    if todo and scheduler:
        from distributed import Client, as_completed as dask_completed
        with Client(scheduler) as client, tempfile.TemporaryDirectory(prefix="uwbench-zip-") as ztmp:
            client.upload_file(package_zip(ztmp))
            futures = {client.submit(run_one, s, key=f"uwbench-{s.key[:16]}-{time.time_ns()}", pure=False): s
                       for s in todo}
            for fut in dask_completed(list(futures)):
                s = futures[fut]
                try:
                    r = fut.result()
                except Exception as e:  # a worker died or could not import uwbench
                    r = {"key": s.key, "input": s.input, "enhancer": s.enhancer, "detector": s.detector,
                         "ok": False, "error": f"dask: {type(e).__name__}: {e}"}
                r["concurrency"] = None
                finish(r)
    elif todo or first:
        conc = _Concurrency()

        ready = {}
        for name, _ in first:
            ready.setdefault(name, threading.Event())

        def rendered_first(name, f):
            try:
                f()
            finally:
                ready[name].set()

        def counted(s):
            if s.input in ready:  # its input's render job (ahead in the pool) renders it, not this run
                ready[s.input].wait()
            with conc as n:
                r = run_one(s)
                r["concurrency"] = max(n, conc.n)
                return r
        with ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
            for name, f in first:
                pool.submit(rendered_first, name, f)
            for fut in as_completed([pool.submit(counted, s) for s in todo]):
                finish(fut.result())
    if bar:
        bar.close()
    return done, failures, reused
