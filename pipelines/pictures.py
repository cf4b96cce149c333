#!/usr/bin/python3
"""Renders docs/img/uwscenesrc-envN-{far,middle,near}.jpg: for each environment, its whole
camera path at one frame per second and, by the truth's mean distance of the markers in view,
the farthest frame, the median one and the nearest. Run as ./uwar pictures [OUTDIR [ENV ...]]
(ENV: only these environments, e.g. env3 env4 after changing those sites)."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "img")
    only = set(sys.argv[2:])
    os.makedirs(out, exist_ok=True)
    # The chapter's video lengths (Table 2), which are the presets' path durations.
    # 480 px wide at the frame's aspect (1920x1440 for env3): videoscale alone keeps the height.
    for env, seconds, height in (("env1", 31, 270), ("env2", 85, 270), ("env3", 160, 360), ("env4", 81, 270)):
        if only and env not in only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            truth = os.path.join(tmp, "truth.jsonl")
            subprocess.run(["gst-launch-1.0", "-q", "uwscenesrc", f"environment={env}", f"num-buffers={seconds}",
                            f"truth-location={truth}",
                            # a 30 fps camera's exposure, though one frame per second is rendered
                            "motion-blur=0.0167", "!", "video/x-raw,framerate=1/1", "!", "videoconvert", "!",
                            "videoscale", "!", f"video/x-raw,width=480,height={height},pixel-aspect-ratio=1/1", "!",
                            "jpegenc", "quality=70", "!", "multifilesink",
                            f"location={tmp}/%03d.jpg"], check=True)
            dist = []
            for line in open(truth):
                t = json.loads(line)
                seen = [m["distance"] for m in t["markers"] if m["visible"] > 0.95]
                if seen:
                    dist.append((sum(seen) / len(seen), t["frame"]))
            dist.sort()
            picks = {"far": dist[-1], "middle": dist[len(dist) // 2], "near": dist[0]}
            for name, (d, frame) in picks.items():
                shutil.copy(os.path.join(tmp, f"{frame:03d}.jpg"),
                            os.path.join(out, f"uwscenesrc-{env}-{name}.jpg"))
                print(f"{env} {name}: frame {frame}, markers at {d:.2f} m")


if __name__ == "__main__":
    main()
