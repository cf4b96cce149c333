"""./uwar bench [detectors|enhancers|pipelines|live|all]: uwar's performance, measured here.

detectors  every detector element fed from appsrc and the libraries called directly
           (OpenCV aruco classic and ARUco3, libapriltag at quad_decimate 1 and 2) on the
           same decoded frames of the four synthetic environments (bench/bench_detectors)
enhancers  every enhancer, element against its lib/ function (bench/bench_enhancers)
pipelines  whole pipelines from files: decode -> uwmbwb -> uwaruco -> uwpose -> uwcountsink
           on env1 (MPEG-4) and env2 (MPEG-2), and with uwoverlay and an MPEG-4 encoder;
           frames per second, CPU use, peak RSS, on 1 and 2 cores
track      uwtrack's cost per 1080p frame (thread-CPU time, its timing meta) on one uwscenesrc
           render of env4 (the sheet, every marker found by uwaruco) teed to four branches:
           RGB and I420 input, all markers found, and recovering (uwaruco ids=0-2: the other
           three of the six are recovered by uwtrack every frame), each followed by uwpose
           filter=kalman: the AR availability, false-pose frames and pose jitter beside the cost
live       uwscenesrc is-live=true at 30 fps through enhance -> detect -> pose -> overlay:
           the latency query, the measured PTS-to-sink delay, frames dropped
Prints the tables and writes them as JSON (--json, default build/bench/bench.json).
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
SYNTH = os.path.join(BUILD, "bench", "synth")
ENVS = {"env1": "env1.mp4", "env2": "env2.ts", "env3": "env3.mp4", "env4": "env4-1080p.mp4"}


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def synth(seconds):
    """The four environments as files (made once; ./uwar synth)."""
    missing = [e for e, f in ENVS.items() if not os.path.exists(os.path.join(SYNTH, f))]
    if missing:
        log(f"bench: writing {seconds} s of {', '.join(missing)} with ./uwar synth")
        for e in missing:
            subprocess.run([os.path.join(ROOT, "uwar"), "synth", "--env", e, "--seconds", str(seconds),
                            "--out", SYNTH], check=True, stdout=subprocess.DEVNULL)
    return {e: os.path.join(SYNTH, f) for e, f in ENVS.items()}


def truth_of(video):
    base = os.path.splitext(video)[0]
    for cand in (base + ".truth.jsonl", base + ".jsonl"):
        if os.path.exists(cand):
            return cand
    return base + ".truth.jsonl"


def bench_detectors(args):
    files = synth(args.seconds)
    out = os.path.join(BUILD, "bench", "detectors.json")
    cmd = [os.path.join(BUILD, "bench", "bench_detectors"), "--frames", str(args.frames),
           "--repeats", str(args.repeats), "--json", out]
    cmd += [f"{v},{truth_of(v)}" for v in files.values()]
    log("bench: " + " ".join(cmd))
    subprocess.run(cmd, check=True)  # one OpenCV thread: bench_detectors sets it
    return json.load(open(out))


def bench_enhancers(args):
    exe = os.path.join(BUILD, "bench", "bench_enhancers")
    r = subprocess.run([exe], capture_output=True, text=True, check=True)
    print(r.stdout)
    return {"table": r.stdout}


def run_measured(cmd, cores):
    """Runs cmd pinned to `cores`; returns wall seconds, CPU seconds, peak RSS MB, rc, stderr."""
    t0 = time.time()
    p = subprocess.Popen(["taskset", "-c", cores] + cmd, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.time() - t0
    err = p.stderr.read()
    rc = os.waitstatus_to_exitcode(status)
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024, rc, err


def count_frames(summary):
    try:
        return json.load(open(summary)).get("frames", 0)
    except (OSError, ValueError):
        return 0


def bench_pipelines(args):
    files = synth(args.seconds)
    rows = []
    tmp = tempfile.mkdtemp(prefix="uwar-bench-")
    for env in ("env1", "env2"):
        src = f"filesrc location={files[env]} ! decodebin ! "
        chain = "uwmbwb ! uwaruco ! uwpose calibration=from-truth approximate-fov=90 ! "
        for label, tail in (("count", f"uwcountsink summary-location={tmp}/s.json"),
                            ("overlay+encode", f"uwoverlay ! tee name=t ! queue ! uwcountsink summary-location={tmp}/s.json "
                                               f"t. ! queue ! videoconvert ! avenc_mpeg4 ! mp4mux ! filesink location={tmp}/o.mp4")):
            desc = src + chain + tail
            for cores in ("0", "0,1"):
                runs = []
                for _ in range(args.repeats):
                    if os.path.exists(f"{tmp}/s.json"):
                        os.remove(f"{tmp}/s.json")
                    wall, cpu, rss, rc, err = run_measured(["gst-launch-1.0", "-q"] + desc.split(), cores)
                    n = count_frames(f"{tmp}/s.json")
                    if rc != 0:
                        log(f"bench: {env} {label} failed: {err.strip()[-300:]}")
                    runs.append((n / wall if wall else 0, cpu / wall if wall else 0, rss, n, rc))
                fps = [r[0] for r in runs]
                rows.append({"env": env, "pipeline": label, "cores": len(cores.split(",")),
                             "fps_median": statistics.median(fps), "fps": fps,
                             "cpu_percent": 100 * statistics.median(r[1] for r in runs),
                             "peak_rss_mb": max(r[2] for r in runs), "frames": runs[0][3],
                             "ok": all(r[4] == 0 for r in runs), "launch": "gst-launch-1.0 " + desc})
                log(f"bench: {env} {label} on {cores}: {statistics.median(fps):.1f} fps")
    return rows


def bench_track(args):
    tmp = tempfile.mkdtemp(prefix="uwar-bench-track-")
    frames = args.track_frames
    branches = [("RGB", "all found", ""), ("RGB", "recovering", " ids=0-2"),
                ("I420", "all found", ""), ("I420", "recovering", " ids=0-2")]
    desc = (f"uwscenesrc environment=env4 num-buffers={frames} path-duration=10 ! "
            "video/x-raw,format=RGB,width=1920,height=1080 ! tee name=t ")
    for i, (fmt, case, ids) in enumerate(branches):
        conv = "" if fmt == "RGB" else "videoconvert ! video/x-raw,format=I420 ! "
        desc += (f"t. ! queue max-size-buffers=0 max-size-bytes=0 max-size-time=0 ! {conv}uwaruco{ids} ! "
                 f"uwtrack name=track{i} board=sheet ! "
                 "uwpose calibration=from-truth board=sheet marker-length=0.15 filter=kalman ! "
                 f"uwcountsink summary-location={tmp}/{i}.json ")
    env = dict(os.environ, UWAR_TIMING_CLOCK="thread-cpu")
    log(f"bench: uwtrack on {frames} frames of env4 at 1920x1080 (thread-CPU time)")
    r = subprocess.run(["nice", "-n", "10", "gst-launch-1.0", "-q"] + desc.split(), env=env,
                       capture_output=True, text=True)
    rows = []
    for i, (fmt, case, ids) in enumerate(branches):
        try:
            d = json.load(open(f"{tmp}/{i}.json"))
        except (OSError, ValueError):
            log(f"bench: track {fmt} {case} failed: {r.stderr.strip()[-300:]}")
            continue
        rows.append({"format": fmt, "case": case, "frames": d.get("frames", 0),
                     "ms_per_frame": d["mean_ms"].get(f"track{i}", float("nan")),
                     "detector_ms": d["mean_ms"].get(f"uwaruco{i}", float("nan")),
                     "recall": d.get("recall"), "precision": d.get("precision"),
                     "recovered_tp": d.get("recovered_tp"), "recovered_fp": d.get("recovered_fp"),
                     "tracked_tp": d.get("tracked_tp"), "tracked_fp": d.get("tracked_fp"),
                     "ar_availability": d.get("ar_availability"), "false_pose_frames": d.get("false_pose_frames"),
                     "pose_jitter_deg": d.get("pose_jitter_deg"),
                     "target_ms": 2.0 if case == "all found" else 5.0,
                     "launch": "UWAR_TIMING_CLOCK=thread-cpu gst-launch-1.0 " + desc})
    return rows


LIVE_CASES = (("env4", 1280, 720, "the SHIELD tablet's 720p, the chapter's live AR device"),
              ("env1", 1920, 1080, "GoPro 1080p"))


def bench_live(args):
    """uwscenesrc is-live=true (a camera: a frame is pushed when its exposure ends, one frame
    of latency) through enhance -> detect -> pose -> overlay into uwcountsink sync=true.
    Measured per frame on the pipeline clock: push time at the source's pad and arrival at
    the sink's; their difference is the time the frame spent in the elements, which
    uwcountsink's per-element times split into work and waiting (held frames)."""
    import gi
    gi.require_version("Gst", "1.0")
    from gi.repository import Gst
    Gst.init(None)
    n = args.live_frames
    rows = []
    tmp = tempfile.mkdtemp(prefix="uwar-live-")
    for env, w, h, what in LIVE_CASES:
        summary = os.path.join(tmp, f"{env}.summary.json")
        desc = (f"uwscenesrc name=src environment={env} is-live=true num-buffers={n} ! "
                f"video/x-raw,format=I420,width={w},height={h} ! uwclahe ! uwaruco ! "
                f"uwpose calibration=from-truth ! uwoverlay ! "
                f"uwcountsink name=sink sync=true qos=true summary-location={summary}")
        pipeline = Gst.parse_launch(desc)
        src, sink = pipeline.get_by_name("src"), pipeline.get_by_name("sink")
        pushed, arrived = {}, {}

        def stamp(table):
            def probe(pad, info):
                clock = pipeline.get_clock()
                if clock is not None:
                    table[info.get_buffer().pts] = clock.get_time() - pipeline.get_base_time()
                return Gst.PadProbeReturn.OK
            return probe

        src.get_static_pad("src").add_probe(Gst.PadProbeType.BUFFER, stamp(pushed))
        sink.get_static_pad("sink").add_probe(Gst.PadProbeType.BUFFER, stamp(arrived))
        pipeline.set_state(Gst.State.PLAYING)
        bus = pipeline.get_bus()
        latency, src_skipped, sink_dropped = None, 0, 0
        t0 = time.time()
        while True:
            msg = bus.timed_pop_filtered(Gst.SECOND // 4, Gst.MessageType.EOS | Gst.MessageType.ERROR |
                                         Gst.MessageType.QOS)
            if latency is None and len(arrived) > 10:
                q = Gst.Query.new_latency()
                if pipeline.query(q):
                    _, lo, hi = q.parse_latency()
                    latency = lo / 1e6
            if msg is None:
                if time.time() - t0 > n / 30 * 4 + 30:
                    log(f"bench: live {env}: timed out")
                    break
                continue
            if msg.type == Gst.MessageType.QOS:
                _, _, dropped = msg.parse_qos_stats()
                if msg.src == src:
                    src_skipped = max(src_skipped, dropped)
                else:
                    sink_dropped = max(sink_dropped, dropped)
                continue
            if msg.type == Gst.MessageType.ERROR:
                log(f"bench: live {env}:", msg.parse_error()[0].message)
            break
        wall = time.time() - t0
        pipeline.set_state(Gst.State.NULL)
        delays = sorted((arrived[p] - pushed[p]) / 1e6 for p in arrived if p in pushed)
        try:
            summ = json.load(open(summary))
        except (OSError, ValueError):
            summ = {}
        work = sum(v for k, v in summ.get("mean_ms", {}).items() if k != "src")
        med = statistics.median(delays) if delays else None
        rows.append({
            "env": env, "size": f"{w}x{h}", "what": what, "launch": "gst-launch-1.0 " + desc,
            "frames_pushed": len(pushed), "frames_at_sink": len(arrived), "frames_rendered": summ.get("frames"),
            "source_skipped": src_skipped, "sink_dropped_late": sink_dropped,
            "fps": len(pushed) / wall if wall else 0,
            "latency_query_ms": latency,
            "in_pipeline_ms_median": med,
            "in_pipeline_ms_p95": delays[int(0.95 * (len(delays) - 1))] if delays else None,
            "in_pipeline_ms_max": delays[-1] if delays else None,
            "element_work_ms_mean": work,
            "source_render_ms_mean": next((v for k, v in summ.get("mean_ms", {}).items()
                                           if k == "src"), None),
        })
        log(f"bench: live {env} {w}x{h}: {rows[-1]}")
    return rows


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "kernel": platform.release(),
            "load": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M")}


def print_tables(res):
    m = res["machine"]
    print(f"\nmachine: {m['cpu']}, {m['cores']} cores, load {m['load'][0]:.1f} at start, {m['date']}")
    if "detectors" in res:
        print("\n| clip | detector | kind | ms/frame | markers | recall | precision |\n|---|---|---|---|---|---|---|")
        for r in res["detectors"]:
            print(f"| {r['clip']} | {r['detector']} | {r['kind']} | {r['ms_median']:.2f} | {r['markers']} | "
                  f"{r['recall']:.3f} | {r['precision']:.3f} |")
    if "pipelines" in res:
        print("\n| env | pipeline | cores | fps | CPU % | peak RSS MB | frames |\n|---|---|---|---|---|---|---|")
        for r in res["pipelines"]:
            print(f"| {r['env']} | {r['pipeline']} | {r['cores']} | {r['fps_median']:.1f} | {r['cpu_percent']:.0f} | "
                  f"{r['peak_rss_mb']:.0f} | {r['frames']} |")
    if "track" in res:
        print("\n| uwtrack 1080p | case | frames | ms/frame (thread CPU) | target | recall | precision | recovered TP/FP | "
              "AR availability (+ kalman) | false-pose frames | jitter deg |"
              "\n|---|---|---|---|---|---|---|---|---|---|---|")
        for r in res["track"]:
            f = lambda v, fmt: "n/a" if v is None else format(v, fmt)
            print(f"| {r['format']} | {r['case']} | {r['frames']} | {r['ms_per_frame']:.2f} | <= {r['target_ms']:.0f} | "
                  f"{r['recall']:.3f} | {r['precision']:.4f} | {r['recovered_tp']}/{r['recovered_fp']} | "
                  f"{f(r['ar_availability'], '.3f')} | {f(r['false_pose_frames'], 'd')} | {f(r['pose_jitter_deg'], '.3f')} |")
    if "live" in res:
        print("\n| source | frames pushed by the source / at the sink / counted by the sink (not dropped late) | skipped by source | dropped late | latency query ms | "
              "in pipeline ms (median, p95, max) | element work ms | source render ms |\n|---|---|---|---|---|---|---|---|")
        for r in res["live"]:
            f = lambda v: "n/a" if v is None else f"{v:.1f}"
            print(f"| {r['env']} {r['size']} live 30 fps | {r['frames_pushed']} / {r['frames_at_sink']} / "
                  f"{r['frames_rendered']} | {r['source_skipped']} | {r['sink_dropped_late']} | "
                  f"{f(r['latency_query_ms'])} | {f(r['in_pipeline_ms_median'])}, {f(r['in_pipeline_ms_p95'])}, "
                  f"{f(r['in_pipeline_ms_max'])} | {f(r['element_work_ms_mean'])} | {f(r['source_render_ms_mean'])} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", nargs="?", default="all", choices=["all", "detectors", "enhancers", "pipelines", "track", "live"])
    ap.add_argument("--frames", type=int, default=300, help="frames per environment (detectors)")
    ap.add_argument("--seconds", type=int, default=10, help="length of the synthetic clips")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--live-frames", type=int, default=300)
    ap.add_argument("--track-frames", type=int, default=30, help="frames of the uwtrack benchmark")
    ap.add_argument("--json", default=os.path.join(BUILD, "bench", "bench.json"))
    args = ap.parse_args()
    res = {"machine": machine(), "command": "./uwar bench " + " ".join(sys.argv[1:])}
    if args.what in ("all", "detectors"):
        res["detectors"] = bench_detectors(args)
    if args.what in ("all", "enhancers"):
        res["enhancers"] = bench_enhancers(args)
    if args.what in ("all", "pipelines"):
        res["pipelines"] = bench_pipelines(args)
    if args.what in ("all", "track"):
        res["track"] = bench_track(args)
    if args.what in ("all", "live"):
        res["live"] = bench_live(args)
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    json.dump(res, open(args.json, "w"), indent=1)
    print_tables(res)
    print(f"\nwritten: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
