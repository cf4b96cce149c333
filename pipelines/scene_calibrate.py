#!/usr/bin/python3
"""Fast calibration of uwscenesrc's sites against the chapter's findings (issue 18).

Renders each environment as the scorer does for `synth:envN?seconds=S` (quick.toml: S = 3):
uwscenesrc into the chapter's codec with uwbench.scenes (env1/3/4 MPEG-4 in MP4, env2 MPEG-2
in a transport stream), decodes it and keeps every STRIDE-th frame (raw I420 + truth JSON
lines), so the frames are quick.toml's frames, compression included, only fewer. Then runs
the chapter's enhancer x detector grid on those files with gst-launch (filesrc !
rawvideoparse ! videoconvert ! uwENH ! videoconvert ! DETECTOR ! uwcountsink, one core, one
OpenCV thread, thread-CPU timing), matches detections to the truth with uwbench's rules and
prints the counts and the issue's ten findings (held / not held). The Baiae input of finding 9
and Table 5 (chapter.BAIAE: env2's site in clearer water, quick.toml's `synth:env2?seconds=3&
turbidity=0.3`) is rendered too, with Table 5's detectors (--set baiae:prop=value changes it, after
its turbidity). --raw renders N raw frames of the whole path instead (no codec; the harness of
session 5).

    /usr/bin/python3 pipelines/scene_calibrate.py [--seconds 3] [--stride 4] [--jobs 2]
        [--out /tmp/cal] [--env env2] [--set env2:turbidity=0.7 ...] [--raw --frames 24]
"""
import argparse
import concurrent.futures as cf
import json
import os
import shlex
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "pipelines"))
from uwbench.experiment import enhancer_launch  # noqa: E402
from uwbench.match import match_frame  # noqa: E402
import scene_findings  # noqa: E402

SIZES = {"env1": (1920, 1080), "env2": (1920, 1080), "env3": (1920, 1440), "env4": (1920, 1080)}
ENH = {
    "original": "none", "gaussian": "gaussian sigma=0.4", "median": "median window=3",
    "bilateral": "bilateral sigma-color=2 sigma-space=4", "histeq": "histeq",
    "clahe2": "clahe clip-limit=2", "clahe4": "clahe clip-limit=4", "clahe6": "clahe clip-limit=6",
    "wb0_100": "wb black-percentile=0 white-percentile=100", "wb3_97": "wb black-percentile=3 white-percentile=97",
    "mbwb0_100": "mbwb black-percentile=0 white-percentile=100",
    "mbwb3_97": "mbwb black-percentile=3 white-percentile=97",
    "deblur1": "deblur weight=1", "deblur19": "deblur weight=1.9", "deblur4": "deblur weight=4",
    "fusion": "fusion", "bcp": "bcp",
}
FIRST = ["original", "gaussian", "median", "bilateral", "histeq", "clahe2", "wb3_97", "mbwb3_97",
         "deblur19", "fusion", "bcp"]
SECOND = ["original", "clahe2", "clahe4", "clahe6", "deblur1", "deblur4", "wb0_100", "wb3_97",
          "mbwb0_100", "mbwb3_97"]
DET = {"aruco": "arucodetect", "apriltag": "apriltagdetect", "uwaruco": "uwaruco", "aruco3": "aruco3detect"}
# Inputs that are a site with other settings, as quick.toml and findings.toml define them:
# name -> (the site, its uwscenesrc properties before any --set).
VARIANTS = {scene_findings.chapter.BAIAE: ("env2", "turbidity=0.3")}
SITES = ("env1", "env2", "env3", "env4")
TABLE5 = [("original", "aruco"), ("original", "uwaruco"), ("original", "aruco3"), ("original", "apriltag"),
          ("mbwb3_97", "aruco")]


def plan(envs, timing=False):
    """The (input, enhancer, detector) runs: the chapter's grid on the sites, Table 5's detectors on
    the variants (baiae); --timing: ARUco alone and after MBUWWB 3/97 on every input."""
    if timing:
        return [(e, x, "aruco") for e in envs for x in ("original", "mbwb3_97")]
    sites = [e for e in envs if e in SITES]
    runs = [(e, x, "aruco") for e in sites for x in dict.fromkeys(FIRST + SECOND)]
    runs += [(e, x, "apriltag") for e in sites for x in SECOND]
    runs += [(e, "original", d) for e in sites for d in ("uwaruco", "aruco3")]
    runs += [(e, x, d) for e in envs if e in VARIANTS for x, d in TABLE5]
    return runs


def site_of(name):
    """The environment an input renders (baiae: env2) and the properties it starts from."""
    return VARIANTS.get(name, (name, ""))


def env_vars(build):
    e = dict(os.environ)
    e["GST_PLUGIN_PATH"] = os.path.join(build, "plugins")
    e["GST_REGISTRY"] = os.path.join(build, "registry.bin")
    return e


def render_encoded(env, seconds, stride, out, props, build):
    """quick.toml's input (synth:ENV?seconds=S, props as its query), encoded and decoded as the
    scorer does; every stride-th frame kept as raw I420 with its truth line."""
    from uwbench import scenes
    site, base = site_of(env)
    fps, _, outputs = scenes.ENVS[site]
    suffix, encode, w, h = outputs[0]
    frames = scenes.frames_of(fps, seconds)
    video = os.path.join(out, f"{env}.{suffix}")
    truth_all = os.path.join(out, f"{env}.all.truth.jsonl")
    extra = [tuple(kv.split("=", 1)) for kv in shlex.split(f"{base} {props}")]
    desc = scenes.pipeline(site, fps, frames, f"{seconds:g}", encode, w, h, video, truth_all, props=extra)
    job = os.path.join(out, f"{env}.render.json")
    json.dump({"pipeline": desc, "fps": list(fps)}, open(job, "w"))
    rc = subprocess.run([sys.executable, "-m", "uwbench.scenes", job],
                        env=dict(env_vars(build), PYTHONPATH=os.path.join(ROOT, "pipelines"))).returncode
    if rc:
        raise RuntimeError(f"rendering {env} failed")
    raw, truth = os.path.join(out, f"{env}.i420"), os.path.join(out, f"{env}.truth.jsonl")
    size = w * h * 3 // 2
    dec = subprocess.Popen(["gst-launch-1.0", "-q", "filesrc", f"location={video}", "!", "decodebin", "!",
                            "videoconvert", "!", f"video/x-raw,format=I420,width={w},height={h}", "!", "fdsink", "fd=1"],
                           stdout=subprocess.PIPE, env=env_vars(build))
    lines = open(truth_all).read().splitlines()
    kept = []
    with open(raw, "wb") as f:
        n = 0
        while True:
            buf = dec.stdout.read(size)
            if len(buf) < size:
                break
            if n % stride == 0:
                f.write(buf)
                kept.append(lines[n])
            n += 1
    dec.wait()
    if n != frames:
        raise RuntimeError(f"{env}: decoded {n} of {frames} frames")
    open(truth, "w").write("\n".join(kept) + "\n")
    return raw, truth


def render(env, frames, out, props, build):
    raw, truth = os.path.join(out, f"{env}.rgb"), os.path.join(out, f"{env}.truth.jsonl")
    site, base = site_of(env)
    w, h = SIZES[site]
    desc = (f"uwscenesrc environment={site} num-buffers={frames} path-duration={frames / 30.0:g} "
            f"truth-location={truth} {base} {props} ! video/x-raw,format=RGB,width={w},height={h},framerate=30/1 ! "
            f"filesink location={raw}")
    subprocess.run(["gst-launch-1.0", "-q"] + shlex.split(desc), check=True, env=env_vars(build))
    return raw, truth


def run(env, raw, enh, det, out, build):
    w, h = SIZES[site_of(env)[0]]
    log = os.path.join(out, f"{env}-{enh}-{det}.jsonl")
    chain = " ! ".join(enhancer_launch(ENH[enh]) + ["videoconvert"]) if ENH[enh] != "none" else "videoconvert"
    fmt = "i420" if raw.endswith(".i420") else "rgb"
    desc = (f"filesrc location={raw} ! rawvideoparse format={fmt} width={w} height={h} framerate=30/1 ! "
            f"videoconvert ! {chain} ! {DET[det]} ! uwcountsink location={log}")
    t0 = time.time()
    p = subprocess.run(["/usr/bin/time", "-f", "%U %S", "taskset", "-c", "0", "gst-launch-1.0", "-q"] + shlex.split(desc),
                       capture_output=True, text=True, env=dict(env_vars(build), OPENCV_FOR_THREADS_NUM="1", UWAR_TIMING_CLOCK="thread-cpu"))
    if p.returncode:
        raise RuntimeError(f"{desc}: {p.stderr[-400:]}")
    u, s = p.stderr.strip().splitlines()[-1].split()
    return log, float(u) + float(s), time.time() - t0


def score(log, truth_lines):
    found = tp = fp = 0
    per_frame = []
    det_us = []
    for line, t in zip(open(log), truth_lines):
        f = json.loads(line)
        dets = [dict(family=m["family"], id=m["id"], corners=m["corners"]) for m in f["markers"]]
        tr = [dict(family=m["family"], id=m["id"], corners=[v for p in m["corners"] for v in p])
              for m in t["markers"] if m["visible"] >= 0.95]
        r = match_frame(tr, dets, 5.0)
        found += len(dets)
        tp += r["tp"]
        fp += r["fp"]
        per_frame.append(len(dets))
        det_us.append(sum(v for k, v in f.get("times_us", {}).items()))
    return {"found": found, "tp": tp, "fp": fp, "per_frame": per_frame,
            "ms_per_frame": sum(det_us) / max(1, len(det_us)) / 1000}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--raw", action="store_true", help="raw frames of the whole path, no codec")
    ap.add_argument("--frames", type=int, default=24, help="--raw: frames per site")
    ap.add_argument("--seconds", type=float, default=3.0, help="as synth:ENV?seconds=S (quick.toml: 3)")
    ap.add_argument("--stride", type=int, default=4, help="keep every STRIDE-th decoded frame")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="/tmp/uwscene-cal")
    ap.add_argument("--env", action="append")
    ap.add_argument("--set", action="append", default=[], help="envN:prop=value (uwscenesrc property)")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--reuse", action="store_true", help="keep rendered files")
    ap.add_argument("--timing", action="store_true", help="only ARUco and MBUWWB 3/97 + ARUco (the timing question)")
    a = ap.parse_args()
    envs = a.env or list(SITES) + list(VARIANTS)
    for e in envs:
        if e not in SITES and e not in VARIANTS:
            ap.error(f"--env {e}: choose one of {', '.join(SITES + tuple(VARIANTS))}")
    os.makedirs(a.out, exist_ok=True)
    props = {e: " ".join(s.split(":", 1)[1] for s in a.set if s.startswith(e + ":")) for e in envs}
    sites = [e for e in envs if e in SITES]
    runs = plan(envs, a.timing)
    t0 = time.time()
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        rendered = {}
        for e in envs:
            raw = os.path.join(a.out, f"{e}.rgb" if a.raw else f"{e}.i420")
            if a.reuse and os.path.exists(raw):
                rendered[e] = (raw, os.path.join(a.out, f"{e}.truth.jsonl"))
        todo = {e: (ex.submit(render, e, a.frames, a.out, props[e], a.build) if a.raw else
                    ex.submit(render_encoded, e, a.seconds, a.stride, a.out, props[e], a.build))
                for e in envs if e not in rendered}
        rendered.update({e: f.result() for e, f in todo.items()})
        print(f"rendered in {time.time() - t0:.0f} s", flush=True)
        truth = {e: [json.loads(l) for l in open(rendered[e][1])] for e in envs}
        futs = {k: ex.submit(run, k[0], rendered[k[0]][0], k[1], k[2], a.out, a.build) for k in runs}
        R = {}
        for k, f in futs.items():
            log, cpu, wall = f.result()
            R[k] = score(log, truth[k[0]])
            R[k]["cpu_s"] = cpu
    print(f"grid in {time.time() - t0:.0f} s")
    exp = {e: sum(1 for t in truth[e] for m in t["markers"] if m["visible"] >= 0.95) for e in envs}
    print("expected (>= 95 % visible):", exp)
    for det in ("aruco", "apriltag"):
        cols = list(dict.fromkeys(FIRST + SECOND)) if det == "aruco" else SECOND
        print(f"\n{det}: found (tp/fp)")
        print("| env | " + " | ".join(cols) + " |")
        for e in sites:
            print(f"| {e} | " + " | ".join(f"{R[(e, x, det)]['found']} ({R[(e, x, det)]['tp']}/{R[(e, x, det)]['fp']})" for x in cols) + " |")
    for k in [k for k in R if k[2] in ("uwaruco", "aruco3")]:
        print(k, R[k]["found"], R[k]["tp"], R[k]["fp"])
    print("\nCPU s of the whole gst-launch (one core): aruco original / mbwb3_97 + aruco, ms/frame in meta")
    for e in [e for e in envs if (e, "mbwb3_97", "aruco") in R]:
        o, m = R[(e, "original", "aruco")], R[(e, "mbwb3_97", "aruco")]
        print(f"{e}: {o['cpu_s']:.1f} / {m['cpu_s']:.1f} s; meta {o['ms_per_frame']:.1f} / {m['ms_per_frame']:.1f} ms")
    if a.timing:
        return
    print("\nfindings:")
    rows = scene_findings.findings(lambda e, x, d: R[(e, x, d)]["found"], lambda e, x, d: R[(e, x, d)]["per_frame"],
                                   envs)
    tim = scene_findings.timing(lambda e, x, d: (len(R[(e, x, d)]["per_frame"]),
                                                 R[(e, x, d)]["ms_per_frame"] * len(R[(e, x, d)]["per_frame"])), envs)
    scene_findings.print_table(rows, tim)
    json.dump({f"{k[0]}|{k[1]}|{k[2]}": v for k, v in R.items()}, open(os.path.join(a.out, "results.json"), "w"))


if __name__ == "__main__":
    main()
