"""uwbench EXPERIMENT.toml [--out DIR] [--jobs N] [--scheduler tcp://HOST:PORT] [--timing]
(./uwar score). Exit code 0: every run done; 1: some run failed; 2: the experiment, an
input, a preset, --out, --cache or --scheduler is wrong (nothing was run)."""
import argparse
import datetime
import json
import os
import resource
import shutil
import signal
import sys
import tempfile
import threading
import time

from uwbench import experiment, files, preflight, provenance, report, runner


def _fail(msg):
    print(f"uwbench: {msg}", file=sys.stderr)
    return 2


def _build_dir():
    return os.path.abspath(os.environ.get("UWAR_BUILD") or os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "..", "build"))


def _check_out(out, runs=True):
    """--out (and --cache) must be a folder we can write; refuses with a message, not a traceback."""
    try:
        os.makedirs(os.path.join(out, "runs") if runs else out, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".uwbench-write-test-"):
            pass
    except OSError as e:
        return f"--out {out}: cannot write there ({e.strerror or e})"
    return None


def _check_scheduler(address):
    """--scheduler must name a Dask scheduler that answers: a message, not a traceback after
    the renders (a malformed address, or nothing listening there)."""
    try:
        from distributed import Client
        with Client(address, timeout=15):
            pass
    except ImportError as e:
        return f"--scheduler needs Dask's distributed module ({e})"
    except (ValueError, TypeError) as e:
        return f"--scheduler {address}: not a scheduler address such as tcp://10.0.0.5:8786 ({e})"
    except (OSError, TimeoutError) as e:
        return f"--scheduler {address}: no Dask scheduler answers there within 15 s ({e})"
    return None


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    ap = argparse.ArgumentParser(prog="uwbench", description="Score enhancer x detector pipelines (docs/scoring.md).")
    ap.add_argument("experiment", help="experiment file (TOML), see docs/scoring.md")
    ap.add_argument("--out", help="report folder (default: results/<experiment name>)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="local runs at once (default: cores)")
    ap.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786: run there")
    ap.add_argument("--timeout", type=float, default=3600, help="seconds one run may take (default 3600)")
    ap.add_argument("--timing", action="store_true",
                    help="run only the grids with table5, one run at a time, for publishable times")
    ap.add_argument("--cache", help="render cache of synthetic inputs (default: $UWBENCH_CACHE or ~/.cache/uwbench)")
    ap.add_argument("--group", type=int, default=runner.GROUP_RUNS,
                    help=f"up to N runs of one input in one gst-launch process, the input decoded once "
                         f"(default {runner.GROUP_RUNS}; 1: a process per run; --timing: 1)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.group < 1:
        ap.error(f"--group must be >= 1, got {args.group}")
    if not args.timeout > 0:
        ap.error(f"--timeout must be > 0 seconds, got {args.timeout:g}")
    t_start = time.time()
    started = datetime.datetime.now(datetime.timezone.utc)
    machine = provenance.machine_info()
    try:
        exp = experiment.load(args.experiment)
    except experiment.ExperimentError as e:
        return _fail(str(e))
    if args.timing:
        exp.grids = [g for g in exp.grids if "table5" in g.tables]
        if not exp.grids:
            return _fail(f"{args.experiment}: --timing: no grid has table5")
        args.jobs = 1
        args.group = 1
    if shutil.which(runner.LAUNCH) is None:
        return _fail(f"{runner.LAUNCH} is not installed")
    out = os.path.abspath(args.out or os.path.join("results", exp.name))
    problem = _check_out(out)
    if problem:
        return _fail(problem)
    build = _build_dir()
    plugin_path = os.path.join(build, "plugins")
    registry = os.path.join(build, "registry-uwbench.bin")
    # The checks run in this process, with the plugins the runs use.
    os.environ["GST_PLUGIN_PATH"] = os.environ.get("UWAR_PLUGIN_PATH") or plugin_path
    os.environ.setdefault("GST_REGISTRY", registry)
    cache = os.path.abspath(args.cache) if args.cache else runner.default_cache_dir()
    if args.scheduler:
        problem = _check_scheduler(args.scheduler)
        if problem:
            return _fail(problem)
    elif any(inp.synthetic for inp in exp.inputs.values()):
        problem = _check_out(cache, runs=False)
        if problem:
            return _fail(problem.replace("--out", "--cache", 1))

    # ---- before any run: the build, every element and property, every input
    try:
        info = provenance.build_info(build)
        combos = experiment.combinations(exp)
        missing = preflight.missing_elements(sorted({n for c in combos for n in experiment.needs(exp, *c)}))
        if missing:
            return _fail(f"{args.experiment}: elements not available: {', '.join(missing)} "
                         f"(plugin path {os.environ['GST_PLUGIN_PATH']})")
        element_props = {}
        for _, e, d in combos:
            for step in experiment.element_steps(exp, e, d):
                if step not in element_props:
                    try:
                        element_props[step] = preflight.element_properties(step)
                    except preflight.PreflightError as err:
                        name = e if step in experiment.enhancer_launch(exp.enhancers[e]) else d
                        kind = "enhancer" if name == e else "detector"
                        raise preflight.PreflightError(f"{kind} '{name}': {err}") from None
        for inp in exp.inputs.values():
            if inp.synthetic:
                props = preflight.check_synth_query(inp)
                every = tuple(sorted((k, v) for k, v in props.items() if k != "truth-location"))
                inp.synth = experiment.SynthSource(**{**inp.synth.__dict__, "every_property": every,
                                                      "build": info["digest"]})
                inp.identity = {"kind": "synth", "render": runner.render_key(inp.synth)}
        truths = preflight.check_inputs(exp)
    except preflight.PreflightError as e:
        return _fail(f"{args.experiment}: {e}")

    run_env = {"UWAR_TIMING_CLOCK": "thread-cpu", "OPENCV_FOR_THREADS_NUM": "1",
               "GLIBC_TUNABLES": os.environ.get("GLIBC_TUNABLES", runner.MALLOC_TUNABLES)}
    specs = experiment.run_specs(exp, info["digest"], element_props, timing=args.timing, plugin_path=plugin_path,
                                 registry=registry, timeout=args.timeout,
                                 cache_dir=None if args.scheduler else cache, env=run_env)

    # ---- render every synthetic input once (locally: in the runs' pool, slowest first, each
    # input's runs after the renders; on Dask each worker renders what its runs lack)
    def child_cpu():  # CPU seconds of every finished child process (renders, gst-launch runs)
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        return ru.ru_utime + ru.ru_stime
    cpu0 = child_cpu()
    render_wall, renders, render_errors = {}, {}, {}
    first = []
    if not args.scheduler:
        todo = {}
        already = runner.load_done(os.path.join(out, "runs"), [s.key for s in specs])
        for inp in exp.inputs.values():
            if inp.synthetic and not inp.synth.live and any(s.input == inp.name and s.key not in already
                                                            for s in specs):
                todo.setdefault(runner.render_key(inp.synth), inp)
        env = dict(os.environ)

        def render_job(inp):
            def job():
                t0 = time.time()
                try:
                    renders[inp.name] = runner.ensure_rendered(inp.synth, cache, env, args.timeout)[2]
                except (RuntimeError, OSError) as e:
                    render_errors[inp.name] = str(e)
                render_wall[inp.name] = time.time() - t0
            return job
        # mpeg2enc (env2) costs ~5x MPEG-4 per frame: start it first
        cost = lambda inp: inp.synth.frames * (5 if "mpeg2enc" in inp.synth.encode else 1)
        order = sorted(todo.values(), key=cost, reverse=True)
        first = [(inp.name, render_job(inp)) for inp in order]
        rank = {inp.name: n for n, inp in enumerate(reversed(order))}
        specs.sort(key=lambda s: rank.get(s.input, -1))  # runs of quickly rendered inputs first

    t_runs = time.time()
    runs_dir = os.path.join(out, "runs")

    def write_run(r):
        files.write_text(os.path.join(runs_dir, r["key"] + ".md"), report.run_page(r))
    # Ctrl-C or SIGTERM: the runs finished so far stay saved (the next start reuses them); the
    # runs and renders in flight are killed, the queued ones never start; no report.
    old_term = None
    if threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _interrupt)
    try:
        done, failures, reused = runner.execute(specs, runs_dir, jobs=args.jobs, scheduler=args.scheduler,
                                                progress=not args.no_progress, write_run=write_run, first=first,
                                                group=args.group)
    except KeyboardInterrupt:
        saved = runner.load_done(runs_dir, [s.key for s in specs])
        print(f"uwbench: interrupted: {len(saved)} of {len(specs)} runs are saved in {runs_dir} (the next start "
              f"reuses them), the runs in flight were stopped and the rest not started; no report written",
              file=sys.stderr)
        return 130
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    for name, err in render_errors.items():
        print(f"uwbench: input '{name}': {err}", file=sys.stderr)
    total_wall = time.time() - t_runs
    render_cpu = sum(runner.RENDER_CPU.values())
    runs_cpu = child_cpu() - cpu0 - render_cpu
    fresh = [r for k, r in done.items() if k not in reused]
    peak = max([r.get("concurrency") or 0 for r in fresh] or [0])
    contention = (f"Contention: --jobs {args.jobs}{' (--timing: one run at a time)' if args.timing else ''}, "
                  f"--group {args.group} (runs of one input in one process, each on its own threads), "
                  f"up to {peak} of this scorer's runs at once, load average at start "
                  f"{machine['loadavg_at_start']}" if not args.scheduler else
                  f"Contention: runs on the Dask cluster {args.scheduler}, unknown other load")
    head = {
        "uwar": f"{info['uwar_version']}, commit {info['commit']}"
                f"{' (dirty, diff ' + str(info['diff_digest']) + ')' if info['dirty'] else ' (clean)'}",
        "GStreamer": info["gstreamer"], "OpenCV": info["opencv"], "libapriltag": info["apriltag"],
        "Python": machine["python"],
        "CPU": f"{machine['cpu']}, {machine['cores']} cores ({machine['usable_cores']} usable), host {machine['host']}",
        "--jobs": args.jobs, "--group": args.group, "scheduler": args.scheduler or "local", "mode": "timing" if args.timing else "full",
        "date": started.strftime("%Y-%m-%d %H:%M:%S UTC"),
        "wall time": f"{time.time() - t_start:.1f} s (renders and runs {total_wall:.1f} s; each render's wall "
                     f"time below)",
        "CPU time of the child processes": f"rendering {render_cpu:.1f} s, runs {runs_cpu:.1f} s "
                                           f"(user + system; what the work costs whatever else the machine runs)",
        "rendered here": ", ".join(f"{k} {v:.1f} s" for k, v in sorted(renders.items()) if v) or "nothing (cached)",
        "render failures": "; ".join(f"{k}: {v}" for k, v in sorted(render_errors.items())) or "none",
        "experiment digest": f"sha256 {exp.digest}",
        "build digest": info["digest"][:16],
        "load average at start": machine["loadavg_at_start"],
        "render cache": cache if not args.scheduler else "each worker's",
    }
    index = [{"input": s.input, "enhancer": s.enhancer, "detector": s.detector, "key": s.key,
              "status": "failed" if s.key in failures else ("reused" if s.key in reused else
                                                            ("done" if s.key in done else "not run"))}
             for s in specs]
    try:
        files.write_text(os.path.join(out, "runs.json"), json.dumps({"runs": index}, indent=1))
        report.write(exp, done, failures, out, head=head, reused=reused, truths=truths, contention=contention)
    except OSError as e:
        return _fail(f"--out {out}: cannot write the report ({e})")
    rendered = sum(v for v in renders.values())
    # The failed runs' reasons here too, not only in report.md (with --no-progress the line
    # below said "1 failed" and nothing else); the first few, the rest in the report.
    for key, r in list(failures.items())[:5]:
        name = f"{r.get('input')} / {r.get('enhancer')} / {r.get('detector')}"
        print(f"uwbench: failed: {name}: {str(r.get('error') or 'unknown')[:300]}", file=sys.stderr)
    if len(failures) > 5:
        print(f"uwbench: ... and {len(failures) - 5} more failed runs (report.md lists each)", file=sys.stderr)
    print(f"uwbench: {len(done)} of {len(specs)} runs done ({len(reused)} reused), {len(failures)} failed; "
          f"rendering {rendered:.1f} s (the renders' wall times added up; {render_cpu:.1f} s CPU), "
          f"renders and runs {total_wall:.1f} s wall "
          f"({runs_cpu:.1f} s CPU in runs); "
          f"report in {os.path.join(out, 'report.md')}",
          file=sys.stderr)
    return 1 if failures else 0


def entry_point():
    sys.exit(main())
