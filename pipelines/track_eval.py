#!/usr/bin/python3
"""uwtrack's measurement (docs/uwtrack.md): per uwscenesrc environment, one rendering scored
twice by uwcountsink, the detector alone and the detector followed by uwtrack (tee after the
detector; uwpose on each branch), and optionally a third branch with uwpose's filter.

  /usr/bin/python3 pipelines/track_eval.py --seconds 10 --envs env1 env2 env3 env4 --out /tmp/te

Prints one table row per environment and branch: markers recall/precision (tracked and
recovered markers count as detections), AR availability, false-pose frames, pose jitter.
Runs gst-launch-1.0 with the built plugin (GST_PLUGIN_PATH must point at build/plugins).
"""
import argparse
import json
import os
import subprocess
import sys

# environment -> (board for uwpose and uwtrack, single-marker length)
TARGET = {"env1": "sheet", "env2": "baiae", "env3": "sheet", "env4": "sheet"}
FPS = {"env1": 30000 / 1001, "env2": 30, "env3": 24, "env4": 30}


def pipeline(env, frames, seconds, detector, out, filt, pose_args="", track_args=""):
    board = TARGET[env]
    pose = f"uwpose calibration=from-truth board={board} marker-length=0.15" + (f" {pose_args}" if pose_args else "")
    track = f"uwtrack board={board}" + (f" {track_args}" if track_args else "") + " ! "
    branches = [("base", ""), ("track", track)]
    if filt:
        branches.append(("filter", track))
    s = (f"uwscenesrc environment={env} num-buffers={frames} path-duration={seconds} ! "
         f"{detector} ! tee name=t ")
    for name, pre in branches:
        extra = f" filter={filt}" if name == "filter" else ""
        s += (f"t. ! queue max-size-buffers=0 max-size-time=0 max-size-bytes=0 ! {pre}{pose}{extra} ! "
              f"uwcountsink summary-location={out}/{env}.{name}.json location={out}/{env}.{name}.jsonl ")
    return s, [b[0] for b in branches]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", nargs="+", default=["env1", "env2", "env3", "env4"])
    ap.add_argument("--seconds", type=float, default=10)
    ap.add_argument("--detector", default="uwaruco")
    ap.add_argument("--filter", default="", help="uwpose filter for a third branch (e.g. one-euro)")
    ap.add_argument("--pose", default="", help="more uwpose settings on every branch (e.g. board-max-uncertainty=0)")
    ap.add_argument("--track", default="", help="more uwtrack settings (e.g. acquire=DICT_6X6_50)")
    ap.add_argument("--out", default="/tmp/uwtrack-eval")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for env in args.envs:
        frames = int(round(args.seconds * FPS[env]))
        desc, names = pipeline(env, frames, args.seconds, args.detector, args.out, args.filter, args.pose, args.track)
        r = subprocess.run(["gst-launch-1.0", "-q", "-e"] + desc.split(), capture_output=True, text=True)
        if r.returncode != 0:
            print(env, "failed:", r.stderr[-2000:], file=sys.stderr)
            continue
        for name in names:
            d = json.load(open(f"{args.out}/{env}.{name}.json"))
            rows.append((env, name, d))
    print("| env | branch | recall | precision | fp | tracked tp/fp | recovered tp/fp | AR availability | "
          "pose frames | false-pose frames | jitter (deg) | ms/frame (uwtrack) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for env, name, d in rows:
        ms = d["mean_ms"].get("uwtrack0", d["mean_ms"].get("uwtrack1", 0)) if name != "base" else 0
        print(f"| {env} | {name} | {d['recall']:.3f} | {d['precision']:.4f} | {d['fp']} | "
              f"{d['tracked_tp']}/{d['tracked_fp']} | {d['recovered_tp']}/{d['recovered_fp']} | "
              f"{d['ar_availability']:.3f} ({d['ar_available_frames']}/{d['ar_frames']}) | {d['pose_frames']} | "
              f"{d['false_pose_frames']} | {d['pose_jitter_deg']:.3f} | {ms:.2f} |")


if __name__ == "__main__":
    main()
