#!/usr/bin/python3
"""Issue 18's timing question: why ARUco after MBUWWB 3/97 is slower than ARUco alone on the
synthetic sites (the chapter found it faster). Renders ENV (default env1, 12 frames of the whole
path) with the sensor noise off, as independent pixels (grain=0) and as the site has it, then
with the seabed/clutter hidden behind a uniform backdrop, and times each element of
`uwmbwb ! arucodetect` against `arucodetect` alone (uwcountsink's times_us, one core, one
OpenCV thread). Prints ms per frame of the detector in each case and its candidate count proxy
(the detector's time is dominated by contour candidates)."""
import json
import os
import shlex
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
env = sys.argv[1] if len(sys.argv) > 1 else "env1"
frames = int(sys.argv[2]) if len(sys.argv) > 2 else 12
w, h = (1920, 1440) if env == "env3" else (1920, 1080)
out = "/tmp/uwscene-timing"
os.makedirs(out, exist_ok=True)
E = dict(os.environ, GST_PLUGIN_PATH=os.path.join(ROOT, "build", "plugins"),
         GST_REGISTRY=os.path.join(ROOT, "build", "registry.bin"), OPENCV_FOR_THREADS_NUM="1")
flat = os.path.join(out, "flat.png")
if not os.path.exists(flat):
    import numpy as np, cv2
    cv2.imwrite(flat, np.full((h // 2, w // 2, 3), (90, 80, 20), np.uint8))
variants = {"noise=0": "noise=0", "noise iid (grain=0)": "grain=0", "site as is": "",
            "site, no seabed/hand/fish (flat backdrop)": f"backdrop-location={flat} hand=false fish=0"}
print(f"| {env} variant | ARUco alone: detector ms | MBUWWB+ARUco: enhancer ms | detector ms |")
print("|---|---|---|---|")
for name, props in variants.items():
    raw = os.path.join(out, "f.rgb")
    subprocess.run(["gst-launch-1.0", "-q"] + shlex.split(
        f"uwscenesrc environment={env} num-buffers={frames} path-duration={frames / 30:g} {props} ! "
        f"video/x-raw,format=RGB,width={w},height={h},framerate=30/1 ! filesink location={raw}"), check=True, env=E)
    res = []
    for chain in ("", "uwmbwb black-percentile=3 white-percentile=97 ! videoconvert ! "):
        log = os.path.join(out, "l.jsonl")
        subprocess.run(["taskset", "-c", "0", "gst-launch-1.0", "-q"] + shlex.split(
            f"filesrc location={raw} ! rawvideoparse format=rgb width={w} height={h} framerate=30/1 ! "
            f"videoconvert ! {chain}arucodetect ! uwcountsink location={log}"), check=True, env=E)
        t = {}
        for line in open(log):
            for k, v in json.loads(line).get("times_us", {}).items():
                t[k] = t.get(k, 0) + v / 1000 / frames
        res.append(t)
    det = lambda t: sum(v for k, v in t.items() if "aruco" in k)
    enh = lambda t: sum(v for k, v in t.items() if "mbwb" in k)
    print(f"| {name} | {det(res[0]):.1f} | {enh(res[1]):.1f} | {det(res[1]):.1f} |", flush=True)
