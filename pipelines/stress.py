"""./uwar stress longrun|media: the long reliability checks of docs/reliability.md.

longrun  a pipeline through every stage (source, enhancer, detector, pose, overlay,
         counting sink) for --frames frames; samples the gst-launch process's RSS, open
         file descriptors and live heap (tests/heapcount.c preloaded: allocations alive and
         their bytes) and reports their growth after warm-up; the verdict on memory is the
         live heap's slope once the camera path has ended.
media    bad media through decodebin -> detector -> uwcountsink: truncated MP4, MPEG-2 with
         corrupted bytes, a zero-length file, a file that is not video, a stream whose
         resolution changes mid-way. Reports what each did and checks nothing was lost.
Prints a Markdown table (pasted into docs/reliability.md) and exits 1 if a check failed.
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))


def gst_launch(args, timeout=None):
    return subprocess.run(["gst-launch-1.0", "-q"] + args, capture_output=True, text=True,
                          timeout=timeout)


def proc_status(pid):
    rss = None
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])  # kB
    return rss, len(os.listdir(f"/proc/{pid}/fd"))


# Seconds and frame rate of each environment's camera path (lib/core/uwar/scene/scene.cpp,
# apply_environment): after it the camera holds still, so the frames stop changing in size
# of what they show.
ENV_PATH = {"env1": (31.0, 30000 / 1001), "env2": (85.0, 30.0), "env3": (160.0, 24.0), "env4": (81.0, 30.0)}


def slope_per_hour(points):
    """Least-squares slope of (seconds, value) points, per hour; None below 3 points."""
    if len(points) < 3:
        return None
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    den = sum((x - mx) ** 2 for x in xs)
    return 3600 * sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / den if den > 0 else 0.0


def read_heap_log(path):
    """tests/heapcount.c's log: (seconds, live allocations, live bytes, RSS bytes) per line."""
    rows = []
    try:
        for line in open(path):
            f = line.split()
            if len(f) == 4:
                rows.append((float(f[0]), int(f[1]), int(f[2]), int(f[3])))
    except OSError:
        pass
    return rows


def longrun(args):
    out = tempfile.mkdtemp(prefix="uwar-longrun-")
    live = "true" if args.live else "false"
    caps = f"video/x-raw,width={args.width},height={args.height} ! " if args.width else ""
    path_duration = f" path-duration={args.path_duration}" if args.path_duration else ""
    frames_path = f"{out}/frames.jsonl"
    pipeline = (f"uwscenesrc environment={args.env}{path_duration} is-live={live} num-buffers={args.frames} ! {caps}"
                f"uwclahe ! uwaruco ! uwpose calibration=from-truth ! uwoverlay ! "
                f"uwcountsink location={frames_path} summary-location={out}/summary.json")
    print(f"longrun: {pipeline}", file=sys.stderr)
    # The live heap (allocations alive and their bytes), counted by tests/heapcount.c's
    # malloc replacement preloaded into gst-launch-1.0: RSS also holds what glibc keeps.
    env = dict(os.environ)
    heap_lib = os.path.join(BUILD, "tests", "libuwheapcount.so")
    heap_path = f"{out}/heap.txt"
    if os.path.exists(heap_lib):
        env["LD_PRELOAD"] = heap_lib + (":" + env["LD_PRELOAD"] if env.get("LD_PRELOAD") else "")
        env["UWAR_HEAP_LOG"] = heap_path
        env["UWAR_HEAP_LOG_INTERVAL"] = str(args.interval)
    else:
        print(f"longrun: {heap_lib} is not built: no live heap", file=sys.stderr)
    # -e: on SIGINT (the --minutes deadline) gst-launch sends EOS, so the summary is complete.
    p = subprocess.Popen(["gst-launch-1.0", "-q", "-e"] + pipeline.split(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 60 * args.minutes if args.minutes else None
    stopped = False
    samples = []  # (seconds, RSS kB, open fds, frames written so far)
    t0 = time.time()
    written, offset = 0, 0
    while p.poll() is None:
        try:
            rss, fds = proc_status(p.pid)
        except (FileNotFoundError, ProcessLookupError):
            break
        if os.path.exists(frames_path):  # count the lines uwcountsink has flushed
            with open(frames_path, "rb") as f:
                f.seek(offset)
                chunk = f.read()
            offset += len(chunk)
            written += chunk.count(b"\n")
        samples.append((time.time() - t0, rss, fds, written))
        if deadline and not stopped and time.time() > deadline:
            p.send_signal(signal.SIGINT)
            stopped = True
        time.sleep(args.interval)
    _, err = p.communicate()
    elapsed = time.time() - t0
    ok = p.returncode == 0
    lines = sum(1 for _ in open(frames_path)) if os.path.exists(frames_path) else 0
    try:
        summary = json.load(open(f"{out}/summary.json"))
    except (OSError, ValueError):
        summary = {}
    expected = summary.get("frames", -1) if stopped else args.frames
    # Warm-up: the first 10 % of the frames (the pools, OpenCV's scratch, the registry).
    warm = [s for s in samples if s[3] >= 0.1 * max(lines, 1)] or samples
    def growth(until):
        part = [s for s in warm if s[3] <= until] or warm[:1]
        return (part[-1][1] - warm[0][1]) / 1024, part[-1][3]
    g_end, _ = growth(lines)
    rows = [("frames written by uwcountsink", f"{lines} of {expected}" + (" (stopped at the deadline)" if stopped else ""),
             lines == expected and summary.get("complete") is True)]
    if lines > 11000:
        g10, at = growth(warm[0][3] + 10000)
        rows.append(("RSS growth over the 10,000 frames after warm-up (MB)",
                     f"{g10:+.2f} (frames {warm[0][3]} -> {at})", g10 < 2))
    # Slopes after warm-up: least-squares lines through (seconds, MB), in MB per hour. RSS is
    # reported, not judged: it also follows what glibc keeps and what the frames show.
    slope = slope_per_hour([(s[0], s[1] / 1024) for s in warm])
    if slope is not None:
        rows.append(("RSS slope after warm-up (MB per hour, least squares; information)",
                     f"{slope:+.3f} over {warm[-1][0] - warm[0][0]:.0f} s, {len(warm)} samples", True))
    # The live heap. The verdict is on the frames after the camera path ended (the content
    # stops changing in size: uwscenesrc's motion-blur box, the detector's candidates and
    # the overlay grow with the target on screen during the approach, a working set that
    # follows the content and is freed again; docs/reliability.md), or after warm-up when
    # the path outlasts the run.
    heap = read_heap_log(heap_path)
    if heap:
        seconds, fps = ENV_PATH.get(args.env, (0.0, 30.0))
        if args.path_duration:
            seconds = args.path_duration
        path_frames = int(seconds * fps)
        # Frame count at a heap sample's time: from the nearest earlier RSS sample.
        def frame_at(t):
            n = 0
            for s in samples:
                if s[0] > t:
                    break
                n = s[3]
            return n
        tagged = [(h, frame_at(h[0])) for h in heap]
        after_warm = [h for h, n in tagged if n >= 0.1 * max(lines, 1)] or heap
        steady = [h for h, n in tagged if n >= max(path_frames, 0.1 * max(lines, 1))]
        still = len(steady) >= 0.2 * len(after_warm) and len(steady) >= 3
        judged = steady if still else after_warm
        where = f"after frame {max(path_frames, int(0.1 * lines))} (camera still)" if still else "after warm-up"
        mb = lambda h: h[2] / 1048576
        # Each sample also holds what the frame in flight has allocated: the resting heap is
        # the least of each tenth of the samples; slopes and growth are those of the minima.
        def resting(part):
            k = max(1, len(part) // 10)
            wins = [part[i:i + k] for i in range(0, len(part) - k + 1, k)]
            return [(sum(h[0] for h in w) / len(w), min(h[1] for h in w), min(h[2] for h in w) / 1048576,
                     min(h[3] for h in w) / 1048576) for w in wins]
        r_all, r = resting(after_warm), resting(judged)
        s_all = slope_per_hour([(w[0], w[2]) for w in r_all])
        rows.append(("live heap after warm-up -> end (MB, resting; allocations alive)",
                     f"{r_all[0][2]:.3f} -> {r_all[-1][2]:.3f} ({r_all[-1][2] - r_all[0][2]:+.3f}); "
                     f"{r_all[0][1]} -> {r_all[-1][1]}" + (f"; slope {s_all:+.3f} MB per hour" if s_all is not None else ""),
                     True))
        s_live = slope_per_hour([(w[0], w[2]) for w in r])
        s_alloc = slope_per_hour([(w[0], w[1]) for w in r])
        s_rss = slope_per_hour([(h[0], h[3] / 1048576) for h in judged])
        hours = (judged[-1][0] - judged[0][0]) / 3600
        grow_mb, grow_n = r[-1][2] - r[0][2], r[-1][1] - r[0][1]
        # A leak of 16 bytes a frame at 2 fps is 0.11 MB per hour, one allocation a frame
        # 7,200 allocations per hour: allowed, 0.1 MB and 100 allocations per hour beyond
        # 64 kB and 50 allocations of noise (a thread's scratch, the clock, a late message).
        flat = grow_mb < 0.1 * hours + 0.0625 and grow_n < 100 * hours + 50
        rows.append((f"live heap {where} (MB, resting; allocations alive)",
                     f"{r[0][2]:.3f} -> {r[-1][2]:.3f} ({grow_mb:+.3f}) over {hours * 3600:.0f} s, "
                     f"{len(judged)} samples; {r[0][1]} -> {r[-1][1]} ({grow_n:+d})", flat))
        if s_live is not None:
            rows.append((f"live heap slope {where} (MB per hour; allocations per hour; information)",
                         f"{s_live:+.3f}; {s_alloc:+.0f}", True))
        if s_rss is not None:
            rows.append((f"RSS slope {where} (MB per hour; information)", f"{s_rss:+.3f}", True))
    fd_growth = (warm[-1][2] - warm[0][2]) if warm else None
    rows += [
        ("RSS after warm-up -> end (MB)",
         f"{warm[0][1] / 1024:.1f} -> {warm[-1][1] / 1024:.1f} (growth {g_end:+.2f})" if warm else "n/a",
         bool(warm) and g_end < 2),
        ("RSS peak (MB)", f"{max(s[1] for s in samples) / 1024:.1f}" if samples else "n/a", True),
        ("open file descriptors after warm-up -> end",
         f"{warm[0][2]} -> {warm[-1][2]}" if warm else "n/a", fd_growth == 0),
        ("exit status", f"{p.returncode} in {elapsed:.0f} s ({lines / max(elapsed, 1e-9):.1f} fps)", ok),
    ]
    if not ok:
        print(err, file=sys.stderr)
    size = f" {args.width}x{args.height}" if args.width else ""
    report(f"longrun: {args.env}{size}, live={live}, {lines} frames", rows)
    shutil.rmtree(out, ignore_errors=True)
    return all(r[2] for r in rows)


def run_count(src_args, out, name, timeout=300):
    """decodebin -> uwaruco -> uwcountsink over src_args; returns (rc, stderr, lines, summary);
    rc None when gst-launch did not end within `timeout` seconds (then killed)."""
    frames, summary = f"{out}/{name}.jsonl", f"{out}/{name}.summary.json"
    try:
        r = gst_launch(src_args + ["!", "decodebin", "!", "videoconvert", "!", "uwaruco", "!",
                                   "uwcountsink", f"location={frames}", f"summary-location={summary}"],
                       timeout=timeout)
    except subprocess.TimeoutExpired:
        r = subprocess.CompletedProcess([], None, "", f"no end within {timeout} s (killed)")
    per_frame = [len(json.loads(l).get("markers", [])) for l in open(frames)] if os.path.exists(frames) else []
    summ = json.load(open(summary)) if os.path.exists(summary) else None
    if summ is not None:
        summ["_markers_per_frame"] = per_frame
    return r.returncode, (r.stderr or r.stdout).strip().splitlines()[-1:] or [""], len(per_frame), summ


def media(args):
    out = tempfile.mkdtemp(prefix="uwar-media-")
    synth = os.path.join(out, "synth")
    subprocess.run([os.path.join(ROOT, "uwar"), "synth", "--env", "env1", "--seconds", "2", "--out", synth],
                   check=True, stdout=subprocess.DEVNULL)
    subprocess.run([os.path.join(ROOT, "uwar"), "synth", "--env", "env2", "--seconds", "2", "--out", synth],
                   check=True, stdout=subprocess.DEVNULL)
    mp4 = next(os.path.join(synth, f) for f in sorted(os.listdir(synth)) if f.endswith(".mp4"))
    mpg = next(os.path.join(synth, f) for f in sorted(os.listdir(synth)) if f.endswith((".mpg", ".ts", ".mpeg")))
    rc, _, full_lines, _ = run_count(["filesrc", f"location={mp4}"], out, "reference")
    cases = []
    data = open(mp4, "rb").read()
    trunc = f"{out}/truncated.mp4"
    open(trunc, "wb").write(data[: len(data) * 6 // 10])
    cases.append(("truncated MP4 (60 % of the file)", trunc))
    raw = bytearray(open(mpg, "rb").read())
    for i in range(len(raw) // 4, len(raw) * 3 // 4, 997):
        raw[i] ^= 0xFF
    bad_mpg = f"{out}/corrupted{os.path.splitext(mpg)[1]}"
    open(bad_mpg, "wb").write(raw)
    cases.append(("MPEG-2 with every 997th byte of its middle half flipped", bad_mpg))
    empty = f"{out}/empty.mp4"
    open(empty, "wb").close()
    cases.append(("zero-length file", empty))
    text = f"{out}/notes.mp4"
    open(text, "w").write("these are a diver's notes, not a video\n" * 100)
    cases.append(("a text file named .mp4", text))
    # Two MPEG-2 transport streams of different frame sizes, back to back in one file.
    parts = []
    for k, (w, h) in enumerate(((960, 540), (640, 360))):
        part = f"{out}/part{k}.ts"
        r = gst_launch(["uwscenesrc", "environment=env4", "num-buffers=30", "!",
                        f"video/x-raw,format=I420,width={w},height={h}", "!", "mpeg2enc", "format=3",
                        "constraints=false", "!", "mpegvideoparse", "!", "mpegtsmux", "!", "filesink",
                        f"location={part}"], timeout=300)
        if r.returncode != 0:
            raise SystemExit(f"stress media: cannot write {part}: {r.stderr.strip()[-300:]}")
        parts.append(open(part, "rb").read())
    resized = f"{out}/resized.ts"
    open(resized, "wb").write(b"".join(parts))
    cases.append(("MPEG-2 TS whose frame size changes mid-way (30 frames 960x540, then 30 at 640x360)", resized))
    rows = [("reference: the whole MP4", f"exit {rc}, {full_lines} lines", rc == 0 and full_lines > 0)]
    for label, path in cases:
        rc, last, lines, summ = run_count(["filesrc", f"location={path}"], out, os.path.basename(path), timeout=60)
        if rc is None and path == empty:
            # GStreamer 1.22's decodebin loses typefind's "stream contains no data" error now
            # and then and waits for ever, with GStreamer's own elements alone as well
            # (filesrc ! decodebin ! videoconvert ! fakesink: 3 of 6 tries hung, session 10).
            # Not uwar's to fix; what uwar owes its user is that the scorer refuses the file
            # before any run. Both are checked: the hang is GStreamer's, the refusal uwar's.
            hung = 0
            for _ in range(6):
                try:
                    gst_launch(["filesrc", f"location={path}", "!", "decodebin", "!", "videoconvert", "!",
                                "fakesink"], timeout=15)
                except subprocess.TimeoutExpired:
                    hung += 1
            sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
            from uwbench.preflight import PreflightError, file_frames
            try:
                file_frames(path)
                refused = None
            except PreflightError as e:
                refused = str(e)
            rows.append((label, f"gst-launch did not end within 60 s (killed): GStreamer's decodebin, "
                                f"without uwar's elements {hung} of 6 tries hung as well; "
                                f"./uwar score refuses it: {(refused or 'NOT refused')[:90]}",
                         hung > 0 and refused is not None))
            continue
        complete = summ.get("complete") if summ else None
        # Either an error that says what is wrong (and a summary marked incomplete), or a
        # clean EOS with the frames that could be decoded, never a crash.
        crashed = rc is None or rc < 0 or rc > 1  # None: no end within the timeout
        consistent = summ is not None and ((rc == 0 and complete) or (rc != 0 and complete is False)) \
            and summ.get("frames", -1) == lines
        detail = ""
        if path == resized and summ:
            # Detection goes on at the new size: markers found in both halves.
            m = summ["_markers_per_frame"]
            halves = (sum(m[:30]), sum(m[30:]))
            detail = f"; markers in frames 0-29: {halves[0]}, 30-59: {halves[1]}"
            consistent = consistent and lines == 60 and halves[0] > 0 and halves[1] > 0
        rows.append((label, f"exit {rc}; {lines} lines; summary complete={complete}{detail}; {last[0][:90]}",
                     not crashed and consistent))
    report("bad media through decodebin ! uwaruco ! uwcountsink", rows)
    shutil.rmtree(out, ignore_errors=True)
    return all(r[2] for r in rows)


def report(title, rows):
    print(f"\n### {title}\n")
    print("| check | result | ok |\n|---|---|---|")
    for name, result, ok in rows:
        print(f"| {name} | {result} | {'yes' if ok else 'NO'} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kind", choices=["longrun", "media"])
    ap.add_argument("--frames", type=int, default=50000)
    ap.add_argument("--env", default="env4")
    ap.add_argument("--live", action="store_true", help="is-live=true (real time: 30 fps)")
    ap.add_argument("--interval", type=float, default=2.0)
    ap.add_argument("--width", type=int, default=0, help="frame size (default: the environment's)")
    ap.add_argument("--minutes", type=float, default=0, help="stop (EOS) after this long instead")
    ap.add_argument("--height", type=int, default=0)
    ap.add_argument("--path-duration", type=float, default=0,
                    help="seconds of uwscenesrc's camera path (default: the environment's); the live heap is judged after it")
    args = ap.parse_args()
    ok = longrun(args) if args.kind == "longrun" else media(args)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
