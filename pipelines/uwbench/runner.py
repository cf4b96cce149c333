"""Running the runs: one gst-launch-1.0 per run, on a local pool or a Dask cluster. Synthetic
inputs are rendered once (render cache, keyed by every uwscenesrc property and the build)
and decoded by every run. Results are written by the client, keyed by digest, so an
interrupted scorer resumes and a changed run re-runs."""
import ctypes
import fcntl
import json
import os
import re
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
# The runs' glibc malloc: keep freed memory instead of returning it to the kernel. With glibc's
# defaults arucodetect (OpenCV's detectMarkers) gets its large per-frame temporaries from the
# kernel again every frame: 56 instead of 10.5 ms thread CPU per 1080p frame on this 2-core VM,
# depending on which thread runs it (behind a queue: 10 ms), so a run's times would depend on
# the pipeline's shape. Fixed thresholds make them the elements' work. docs/scoring.md.
MALLOC_TUNABLES = "glibc.malloc.trim_threshold=268435456:glibc.malloc.mmap_threshold=33554432"
RENDER_CPU = {}    # render key -> CPU seconds of the renders this process made


# Ctrl-C (SIGINT) or SIGTERM: stop() sets STOP and kills every child this process started;
# the runs and renders in flight then return without a result and none is started after.
STOP = threading.Event()
_LIVE = set()
_LIVE_LOCK = threading.Lock()


class Interrupted(Exception):
    """The scorer was interrupted: the run or render in progress has no result."""


def stop():
    STOP.set()
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for proc in procs:
        try:
            proc.kill()
        except OSError:
            pass


def _start(args, **kw):
    """subprocess.Popen(args, **kw), registered so that stop() kills it; Interrupted after stop()."""
    with _LIVE_LOCK:
        if STOP.is_set():
            raise Interrupted()
        proc = subprocess.Popen(args, preexec_fn=_die_with_parent, **kw)
        _LIVE.add(proc)
    return proc


def _done(proc):
    with _LIVE_LOCK:
        _LIVE.discard(proc)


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
            # Reused only while the files are the sizes they were written at (a truncated or
            # replaced file is rendered again instead of failing every run that reads it).
            try:
                with open(meta) as f:
                    sizes = json.load(f).get("bytes") or {}
            except (OSError, ValueError):
                sizes = {}
            if sizes.get("video") == os.path.getsize(video) and sizes.get("truth") == os.path.getsize(truth):
                return video, truth, 0.0
            os.remove(meta)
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
            proc = _start([sys.executable, "-m", "uwbench.scenes", job.name], env=penv, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
            try:
                stdout, stderr = proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
                raise RuntimeError(f"rendering {src.element()} timed out after {timeout} s") from None
            finally:
                _done(proc)
        finally:
            os.unlink(job.name)
        if STOP.is_set():
            raise Interrupted()
        if proc.returncode != 0:
            raise RuntimeError(f"rendering '{desc}' failed ({proc.returncode}): {(stderr or stdout)[-800:]}")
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
                                           "seconds": seconds, "cpu_seconds": cpu,
                                           "bytes": {"video": os.path.getsize(video),
                                                     "truth": os.path.getsize(truth)}}))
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


def _warnings(text, branch=None):
    """The element warnings gst-launch printed (GST_ELEMENT_WARNING: 'from element /GstPipeline:../uwpose0:
    no truth metadata with a camera; no pose'), once each. branch (a group's b<N>): the warnings
    of that branch's renamed elements and those of the elements no branch is named in."""
    out = []
    for line in text.splitlines():
        if not line.startswith("WARNING: from element"):
            continue
        msg = line[len("WARNING: "):].strip()
        named = re.search(r"/b(\d+)_", msg)
        if branch is not None and named and f"b{named.group(1)}" != branch:
            continue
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


class _Launched:
    def __init__(self, returncode, stdout, stderr, cpu_seconds):
        self.returncode, self.stdout, self.stderr, self.cpu_seconds = returncode, stdout, stderr, cpu_seconds


def _launch(args, env, timeout, tmp):
    """Runs args (gst-launch) with its stdout and stderr in files of tmp; returns its exit code,
    output and CPU seconds (user + system of it and its threads, from wait4). Raises
    subprocess.TimeoutExpired after timeout s (the process is killed)."""
    out_path, err_path = os.path.join(tmp, "launch.stdout"), os.path.join(tmp, "launch.stderr")
    with open(out_path, "w+b") as out, open(err_path, "w+b") as err:
        proc = _start(args, env=env, stdout=out, stderr=err)
        expired = threading.Event()

        def kill():
            expired.set()
            proc.kill()
        timer = threading.Timer(timeout, kill)
        timer.start()
        try:
            _, status, ru = os.wait4(proc.pid, 0)
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        finally:
            timer.cancel()
            _done(proc)
        if STOP.is_set():
            raise Interrupted()
        proc.returncode = os.waitstatus_to_exitcode(status)
        if expired.is_set():
            raise subprocess.TimeoutExpired(args, timeout)
        out.seek(0)
        err.seek(0)
        return _Launched(proc.returncode, out.read().decode(errors="replace"), err.read().decode(errors="replace"),
                         round(ru.ru_utime + ru.ru_stime, 3))


def _input_source(spec, result):
    """The source part of spec's pipeline and its truth (rendering a synthetic input first);
    None after recording the error in result."""
    if spec.synth is None:
        return spec.source_launch, None
    try:
        video, truth_path, secs = ensure_rendered(spec.synth, spec.cache_dir or default_cache_dir(), _gst_env(spec),
                                                  spec.timeout)
    except (RuntimeError, OSError) as e:
        result["error"] = f"render: {e}"
        return None
    result["render_seconds"] = secs
    return f"filesrc location={shlex.quote(video)} ! decodebin", load_truth(truth_path)


def _new_result(spec):
    return {"key": spec.key, "ok": False, "input": spec.input, "enhancer": spec.enhancer,
            "detector": spec.detector, "host": os.uname().nodename, "pid": os.getpid(),
            "loadavg": [round(x, 2) for x in os.getloadavg()], "render_seconds": 0.0}


def _check_output(spec, result, summary_path, frames_path, truth):
    """A run's (or a group branch's) result from its uwcountsink files: ok, or failed with why
    (no readable result, stopped before the end, a frame count that is not the input's)."""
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
    result.update(ok=True, summary=summary, frames=frames)
    return result


def run_one(spec):
    """Runs one pipeline; returns the result as a dict (never raises), on the process that
    runs it (a worker has only what the spec holds and the uwbench package shipped)."""
    t0 = time.time()
    result = _new_result(spec)
    env = _gst_env(spec)
    src = _input_source(spec, result)
    if src is None:
        return result
    source, truth = src
    t_run = time.time()
    with tempfile.TemporaryDirectory(prefix="uwbench-") as tmp:
        frames_path, summary_path = os.path.join(tmp, "frames.jsonl"), os.path.join(tmp, "summary.json")
        desc = (f"{source} ! {spec.middle} ! uwcountsink location={shlex.quote(frames_path)} "
                f"summary-location={shlex.quote(summary_path)} match-distance={spec.match_distance}")
        result["launch"] = f"{LAUNCH} -e {desc}"
        try:
            proc = _launch([LAUNCH, "-e"] + shlex.split(desc), env, spec.timeout, tmp)
        except subprocess.TimeoutExpired:
            result["error"] = f"timed out after {spec.timeout} s"
            return result
        except OSError as e:
            result["error"] = f"cannot run {LAUNCH}: {e}"
            return result
        result["seconds"] = round(time.time() - t_run, 3)
        result["cpu_seconds"] = proc.cpu_seconds
        result["log"] = (proc.stderr + proc.stdout)[-LOG_LIMIT:]
        result["exit_code"] = proc.returncode
        result["warnings"] = _warnings(proc.stderr + proc.stdout)
        errors = _errors(proc.stderr + proc.stdout)
        if proc.returncode != 0 or errors:
            result["error"] = "; ".join(errors[:3]) or (proc.stderr.strip()[-500:] or f"exit code {proc.returncode}")
            return result
        _check_output(spec, result, summary_path, frames_path, truth)
    if result["ok"]:
        result["wall_seconds"] = round(time.time() - t0, 3)
    return result


# ---- groups: the runs of one input in one gst-launch process, the input decoded once

GROUP_RUNS = 8   # --group's default
GROUP_QUEUE = "queue max-size-buffers=2 max-size-bytes=0 max-size-time=0"
_OUR_NAME = re.compile(r"(?<!\S)name=(enh\d+|det)(?!\S)")
_PREFIX = re.compile(r"^[cb]\d+_")


def split_middle(spec):
    """(chain, detector) of a run's middle: from the spec, or split at its last ' ! '."""
    if spec.detect:
        return spec.chain, spec.detect
    chain, _, detect = spec.middle.rpartition(" ! ")
    return chain, detect


def plan_groups(specs, max_runs):
    """The runs in groups that share one process: runs of the same input, up to max_runs of
    them, the runs of one shareable chain (enhancers whose frames do not depend on the
    detector) kept together where they fit. max_runs 1 (or --timing runs): one run each."""
    by_input = {}
    for s in specs:
        by_input.setdefault(s.input, []).append(s)
    groups = []
    for runs in by_input.values():
        if max_runs <= 1 or any(s.timing for s in runs):
            groups += [[s] for s in runs]
            continue
        chains = {}
        for n, s in enumerate(runs):
            chains.setdefault(split_middle(s)[0] if s.shares_chain else n, []).append(s)
        current = []
        for members in chains.values():
            while members:
                if len(current) + len(members) > max_runs and current:
                    groups.append(current)
                    current = []
                take, members = members[:max_runs - len(current)], members[max_runs - len(current):]
                current += take
        if current:
            groups.append(current)
    return groups


def group_launch(specs, source, tmp):
    """The gst-launch description of a group: the source once, a tee, per chain a queue and the
    chain (renamed c<N>_enh0..), per detector (behind a second tee when a chain feeds several)
    a queue, the detector (b<N>_det) and its own uwcountsink. Returns (description, [(frames
    path, summary path)] per spec)."""
    chains = {}
    for n, s in enumerate(specs):
        chain = split_middle(s)[0]
        chains.setdefault((chain, None) if s.shares_chain else (chain, n), []).append(n)
    parts, paths = [f"{source} ! tee name=src"], [None] * len(specs)

    def tail(n):
        s = specs[n]
        paths[n] = (os.path.join(tmp, f"b{n}.frames.jsonl"), os.path.join(tmp, f"b{n}.summary.json"))
        detect = _OUR_NAME.sub(lambda m: f"name=b{n}_{m.group(1)}", split_middle(s)[1])
        return (f"{detect} ! uwcountsink name=b{n}_sink location={shlex.quote(paths[n][0])} "
                f"summary-location={shlex.quote(paths[n][1])} match-distance={s.match_distance}")
    for c, ((chain, _), members) in enumerate(chains.items()):
        chain = _OUR_NAME.sub(lambda m: f"name=c{c}_{m.group(1)}", chain)
        head = f"src. ! {GROUP_QUEUE} ! {chain}"
        if len(members) == 1:
            parts.append(f"{head} ! {tail(members[0])}")
        else:
            parts.append(f"{head} ! tee name=t{c}")
            parts += [f"t{c}. ! {GROUP_QUEUE} ! {tail(n)}" for n in members]
    return "  ".join(parts), paths


def _strip_prefixes(result):
    """Element names in a branch's times back to the run's own (enh0.., det)."""
    for f in result.get("frames", []):
        if "times_us" in f:
            f["times_us"] = {_PREFIX.sub("", k): v for k, v in f["times_us"].items()}
    summary = result.get("summary")
    if summary and "mean_ms" in summary:
        summary["mean_ms"] = {_PREFIX.sub("", k): v for k, v in summary["mean_ms"].items()}


def run_group(specs):
    """Runs a group of runs of one input (plan_groups) in one gst-launch, the input decoded
    once; returns one result per spec (never raises). Every run still has its own detector
    and uwcountsink and is checked on its own; a run that is not done in the group (the
    pipeline failed, it stopped early, its frame count is wrong) runs again alone, so a
    failure is its own run's and never another's."""
    if len(specs) == 1:
        return [run_one(specs[0])]
    t0 = time.time()
    results = [_new_result(s) for s in specs]
    src = _input_source(specs[0], results[0])
    if src is None:
        for r in results[1:]:
            r["error"] = results[0]["error"]
        return results
    source, truth = src
    timeout = specs[0].timeout * len(specs)
    group_error = None
    with tempfile.TemporaryDirectory(prefix="uwbench-group-") as tmp:
        desc, paths = group_launch(specs, source, tmp)
        launch = f"{LAUNCH} -e {desc}"
        t_run = time.time()
        try:
            proc = _launch([LAUNCH, "-e"] + shlex.split(desc), _gst_env(specs[0]), timeout, tmp)
        except subprocess.TimeoutExpired:
            proc, group_error = None, f"the group timed out after {timeout} s"
        except OSError as e:
            proc, group_error = None, f"cannot run {LAUNCH}: {e}"
        if proc is not None:
            errors = _errors(proc.stderr + proc.stdout)
            if proc.returncode != 0 or errors:
                group_error = "; ".join(errors[:3]) or (proc.stderr.strip()[-500:] or f"exit code {proc.returncode}")
        seconds = round(time.time() - t_run, 3)
        for n, (s, r) in enumerate(zip(specs, results)):
            frames_path, summary_path = paths[n]
            alone = (f"{source} ! {s.middle} ! uwcountsink location={shlex.quote(frames_path)} "
                     f"summary-location={shlex.quote(summary_path)} match-distance={s.match_distance}")
            r.update(launch=f"{LAUNCH} -e {alone}", group_launch=launch,
                     group={"runs": len(specs), "branch": f"b{n}", "seconds": seconds,
                            "cpu_seconds": proc.cpu_seconds if proc else None},
                     render_seconds=results[0]["render_seconds"] if n else r["render_seconds"])
            if proc is None:
                continue
            r.update(seconds=seconds, log=(proc.stderr + proc.stdout)[-LOG_LIMIT:], exit_code=proc.returncode,
                     warnings=_warnings(proc.stderr + proc.stdout, f"b{n}"))
            if group_error is None:
                _check_output(s, r, summary_path, frames_path, truth)
                _strip_prefixes(r)
    out = []
    for s, r in zip(specs, results):
        if STOP.is_set():
            raise Interrupted()
        if r["ok"]:
            r["wall_seconds"] = round(time.time() - t0, 3)
            out.append(r)
        else:  # isolate it: alone, as if it had never been in the group
            alone = run_one(s)
            alone["after_group"] = group_error or r.get("error")
            out.append(alone)
    return out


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

    def enter(self, k=1):
        with self.lock:
            self.n += k
            self.peak = max(self.peak, self.n)
            return self.n

    def leave(self, k=1):
        with self.lock:
            self.n -= k


def execute(specs, runs_dir, jobs=None, scheduler=None, progress=True, write_run=None, first=(), group=1):
    """Runs what is not done yet; returns (results by key, failures by key, reused keys).
    group: up to this many runs of one input in one process (plan_groups, run_group).
    first: (input name, callable) pairs (local only) that go into the same pool before the runs: the renders,
    so that runs of an input already rendered use a core while a slow input still renders
    (the runs of the inputs in `first`'s order come after them)."""
    os.makedirs(runs_dir, exist_ok=True)
    STOP.clear()  # an earlier interrupted execute() in this process stops nothing here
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
            futures = {client.submit(run_group, g, key=f"uwbench-{g[0].key[:16]}-{time.time_ns()}", pure=False): g
                       for g in plan_groups(todo, group)}
            try:
                for fut in dask_completed(list(futures)):
                    g = futures[fut]
                    try:
                        rs = fut.result()
                    except Exception as e:  # a worker died or could not import uwbench
                        rs = [{"key": s.key, "input": s.input, "enhancer": s.enhancer, "detector": s.detector,
                               "ok": False, "error": f"dask: {type(e).__name__}: {e}"} for s in g]
                    for r in rs:
                        r["concurrency"] = None
                        finish(r)
            except KeyboardInterrupt:
                client.cancel(list(futures))
                raise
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

        def counted(g):
            if g[0].input in ready:  # its input's render job (ahead in the pool) renders it, not this run
                ready[g[0].input].wait()
            if STOP.is_set():
                return []
            n = conc.enter(len(g))
            try:
                rs = run_group(g)
                peak = max(n, conc.n)
            except Interrupted:
                return []
            finally:
                conc.leave(len(g))
            for r in rs:
                r["concurrency"] = peak
            return rs
        pool = ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1)
        try:
            for name, f in first:
                pool.submit(rendered_first, name, f)
            for fut in as_completed([pool.submit(counted, g) for g in plan_groups(todo, group)]):
                rs = fut.result()
                if STOP.is_set():
                    break
                for r in rs:
                    finish(r)
        except KeyboardInterrupt:
            # The runs finished so far are saved (finish); those in flight are killed and
            # give no result, the queued ones do not start.
            stop()
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            if bar:
                bar.close()
                bar = None
    if bar:
        bar.close()
    return done, failures, reused
