#!/usr/bin/python3
"""Fast calibration of uwscenesrc's sites against the chapter's findings (issue 18).

Renders N frames of each environment's whole path ONCE (raw RGB + truth JSON lines, as
`synth:envN?seconds=S` would give them, but N frames), then runs the chapter's enhancer x
detector grid on those files with gst-launch (filesrc ! rawvideoparse ! videoconvert ! uwENH
! videoconvert ! DETECTOR ! uwcountsink), matches detections to the truth with uwbench's
rules and prints the counts and the ten findings (held / not held).

    /usr/bin/python3 pipelines/scene_calibrate.py [--frames 30] [--jobs 2] [--out /tmp/cal]
        [--env env2] [--set env2:turbidity=0.7 ...]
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


def env_vars(build):
    e = dict(os.environ)
    e["GST_PLUGIN_PATH"] = os.path.join(build, "plugins")
    e["GST_REGISTRY"] = os.path.join(build, "registry.bin")
    return e


def render(env, frames, out, props, build):
    raw, truth = os.path.join(out, f"{env}.rgb"), os.path.join(out, f"{env}.truth.jsonl")
    w, h = SIZES[env]
    desc = (f"uwscenesrc environment={env} num-buffers={frames} path-duration={frames / 30.0:g} "
            f"truth-location={truth} {props} ! video/x-raw,format=RGB,width={w},height={h},framerate=30/1 ! "
            f"filesink location={raw}")
    subprocess.run(["gst-launch-1.0", "-q"] + shlex.split(desc), check=True, env=env_vars(build))
    return raw, truth


def run(env, raw, enh, det, out, build):
    w, h = SIZES[env]
    log = os.path.join(out, f"{env}-{enh}-{det}.jsonl")
    chain = " ! ".join(enhancer_launch(ENH[enh]) + ["videoconvert"]) if ENH[enh] != "none" else "videoconvert"
    desc = (f"filesrc location={raw} ! rawvideoparse format=rgb width={w} height={h} framerate=30/1 ! "
            f"videoconvert ! {chain} ! {DET[det]} ! uwcountsink location={log}")
    t0 = time.time()
    p = subprocess.run(["/usr/bin/time", "-f", "%U %S", "taskset", "-c", "0", "gst-launch-1.0", "-q"] + shlex.split(desc),
                       capture_output=True, text=True, env=dict(env_vars(build), OPENCV_FOR_THREADS_NUM="1"))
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


def findings(R, envs):
    a = lambda e, enh: R[(e, enh, "aruco")]["found"]
    t = lambda e, enh: R[(e, enh, "apriltag")]["found"]
    out = []
    def add(n, text, held, detail):
        out.append((n, text, held, detail))
    if "env2" in envs:
        add(1, "env2: ARUco original < 15 % of AprilTag", a("env2", "original") < 0.15 * t("env2", "original"),
            f"{a('env2', 'original')} vs {t('env2', 'original')}")
        ratios = {e: a("env2", e) / max(1, a("env2", "original")) for e in FIRST[1:]}
        add(2, "env2: every enhancer >= x3 ARUco", all(r >= 3 for r in ratios.values()),
            ", ".join(f"{k} x{v:.1f}" for k, v in ratios.items()))
        best = max(FIRST[1:], key=lambda e: a("env2", e))
        add(3, "env2: MBUWWB 3/97 is ARUco's best", a("env2", "mbwb3_97") >= a("env2", best),
            f"mbwb3_97 {a('env2', 'mbwb3_97')}, best {best} {a('env2', best)}")
    o = [e for e in ("env1", "env3", "env4") if e in envs]
    bad = [(e, x, a(e, x), a(e, "original")) for e in o for x in FIRST[1:]
           if not (0.7 * a(e, "original") <= a(e, x) <= 1.1 * a(e, "original"))]
    add(4, "env1/3/4: every enhancer within -30..+10 % of ARUco original", not bad,
        "; ".join(f"{e} {x} {v}/{b}" for e, x, v, b in bad[:8]) or "all within")
    c2 = {e: a(e, "clahe2") - a(e, "original") for e in envs}
    add(5, "CLAHE 2 raises ARUco in env1, env2, lowers in env3, env4",
        all(c2[e] > 0 for e in ("env1", "env2") if e in envs) and all(c2[e] < 0 for e in ("env3", "env4") if e in envs),
        ", ".join(f"{e} {a(e, 'original')}->{a(e, 'clahe2')}" for e in envs))
    add(6, "MBUWWB 3/97 >= WB 3/97 (ARUco) everywhere", all(a(e, "mbwb3_97") >= a(e, "wb3_97") for e in envs),
        ", ".join(f"{e} {a(e, 'mbwb3_97')}/{a(e, 'wb3_97')}" for e in envs))
    add(7, "AprilTag original within 5 % of its best enhanced",
        all(t(e, "original") >= 0.95 * max(t(e, x) for x in SECOND) for e in envs),
        ", ".join(f"{e} {t(e, 'original')}/{max(t(e, x) for x in SECOND)}" for e in envs))
    add(8, "CLAHE 6 lowers AprilTag everywhere", all(t(e, "clahe6") < t(e, "original") for e in envs),
        ", ".join(f"{e} {t(e, 'original')}->{t(e, 'clahe6')}" for e in envs))
    if "env2" in envs:
        u, ap, ar, a3, am = (R[("env2", "original", "uwaruco")]["found"], t("env2", "original"), a("env2", "original"),
                             R[("env2", "original", "aruco3")]["found"], a("env2", "mbwb3_97"))
        add(9, "Baiae: UWARUco >= 0.95 AprilTag, ARUco+MBUWWB > ARUco > ARUco3",
            u >= 0.95 * ap and am > ar > a3, f"uwaruco {u}, apriltag {ap}, aruco+mbwb {am}, aruco {ar}, aruco3 {a3}")
    if "env1" in envs:
        n = len(R[("env1", "original", "aruco")]["per_frame"])
        k = max(1, n // 3)
        gain_far = sum(sum(R[("env1", x, "aruco")]["per_frame"][:k]) - sum(R[("env1", "original", "aruco")]["per_frame"][:k]) for x in FIRST[1:])
        gain_near = sum(sum(R[("env1", x, "aruco")]["per_frame"][-k:]) - sum(R[("env1", "original", "aruco")]["per_frame"][-k:]) for x in FIRST[1:])
        add(10, "env1: enhancers gain most in the far third, converge near", gain_far > gain_near and abs(gain_near) <= 0.1 * k * 6 * len(FIRST[1:]),
            f"summed gain far third {gain_far}, near third {gain_near}")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="/tmp/uwscene-cal")
    ap.add_argument("--env", action="append")
    ap.add_argument("--set", action="append", default=[], help="envN:prop=value (uwscenesrc property)")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--reuse", action="store_true", help="keep rendered files")
    a = ap.parse_args()
    envs = a.env or ["env1", "env2", "env3", "env4"]
    os.makedirs(a.out, exist_ok=True)
    props = {e: " ".join(s.split(":", 1)[1] for s in a.set if s.startswith(e + ":")) for e in envs}
    runs = [(e, x, "aruco") for e in envs for x in dict.fromkeys(FIRST + SECOND)]
    runs += [(e, x, "apriltag") for e in envs for x in SECOND]
    runs += [(e, "original", d) for e in envs for d in ("uwaruco", "aruco3") if e == "env2"]
    t0 = time.time()
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        rendered = {}
        for e in envs:
            raw = os.path.join(a.out, f"{e}.rgb")
            if a.reuse and os.path.exists(raw):
                rendered[e] = (raw, os.path.join(a.out, f"{e}.truth.jsonl"))
        todo = {e: ex.submit(render, e, a.frames, a.out, props[e], a.build) for e in envs if e not in rendered}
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
        for e in envs:
            print(f"| {e} | " + " | ".join(f"{R[(e, x, det)]['found']} ({R[(e, x, det)]['tp']}/{R[(e, x, det)]['fp']})" for x in cols) + " |")
    for k in [k for k in R if k[2] in ("uwaruco", "aruco3")]:
        print(k, R[k]["found"], R[k]["tp"], R[k]["fp"])
    print("\nCPU s of the whole gst-launch (one core): aruco original / mbwb3_97 + aruco, ms/frame in meta")
    for e in envs:
        o, m = R[(e, "original", "aruco")], R[(e, "mbwb3_97", "aruco")]
        print(f"{e}: {o['cpu_s']:.1f} / {m['cpu_s']:.1f} s; meta {o['ms_per_frame']:.1f} / {m['ms_per_frame']:.1f} ms")
    print("\nfindings:")
    held = 0
    for n, text, h, d in findings(R, envs):
        held += bool(h)
        print(f"| {n} | {text} | {'held' if h else 'not held'} | {d} |")
    print(f"held: {held}")
    json.dump({f"{k[0]}|{k[1]}|{k[2]}": v for k, v in R.items()}, open(os.path.join(a.out, "results.json"), "w"))


if __name__ == "__main__":
    main()
