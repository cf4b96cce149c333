#!/usr/bin/python3
"""./uwar synth: synthetic underwater marker videos of the chapter's four sites, each in the
file type it was recorded in (Table 2), with its ground-truth JSON-lines file beside it.

  env1  MPEG-4 part 2 in MP4, 1920x1080, 29.97 fps, 31 s
  env2  MPEG-2 in an MPEG transport stream, 1920x1080, 30 fps, 85 s
  env3  MPEG-4 part 2 in MP4, 1920x1440, 24 fps, 160 s
  env4  MPEG-4 part 2 in MP4 at 1920x1080 and raw YUV (y4m) at 1280x720, 30 fps, 81 s

Runs gst-launch-1.0 with the built plugin (GST_PLUGIN_PATH from ./uwar).
"""
import argparse
import os
import sys

from uwbench.scenes import ENVS, frames_of, pipeline, render  # the one table of the sites


def main(argv=None):
    ap = argparse.ArgumentParser(prog="./uwar synth", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="all", choices=list(ENVS) + ["all"])
    ap.add_argument("--seconds", type=float, default=None,
                    help="length of each video (default: the chapter's lengths)")
    ap.add_argument("--out", default=os.path.join(os.environ.get("UWAR_BUILD", "build"), "synth"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.seconds is not None and not args.seconds > 0:
        ap.error(f"--seconds must be positive, got {args.seconds}")
    try:
        os.makedirs(args.out, exist_ok=True)
        if not os.access(args.out, os.W_OK):
            raise PermissionError(13, "Permission denied")
    except OSError as e:
        print(f"synth: --out {args.out}: cannot write there ({e.strerror or e})", file=sys.stderr)
        return 2
    envs = list(ENVS) if args.env == "all" else [args.env]
    try:
        return write_all(args, envs)
    except KeyboardInterrupt:
        print("synth: interrupted; the files finished before are kept, the one being written is removed",
              file=sys.stderr)
        return 130


def write_all(args, envs):
    """Each video and its truth are written as .part files and get their names only when
    gst-launch ended well: an interrupted or failed render leaves no file that looks whole."""
    for env in envs:
        fps, length, outputs = ENVS[env]
        seconds = args.seconds if args.seconds is not None else length
        frames = frames_of(fps, seconds)
        for suffix, encode, w, h in outputs:
            base = env if len(outputs) == 1 else f"{env}-{h}p"
            video = os.path.join(args.out, f"{base}.{suffix}")
            truth = os.path.join(args.out, f"{base}.truth.jsonl")
            parts = (video + ".part", truth + ".part")
            desc = pipeline(env, fps, frames, seconds, encode, w, h, parts[0], parts[1], args.seed)
            print(f"synth: {video} ({w}x{h}, {frames} frames) + {os.path.basename(truth)}",
                  file=sys.stderr)
            try:
                rc = render(desc, fps)
                if rc == 0:
                    os.replace(parts[0], video)
                    os.replace(parts[1], truth)
            finally:
                for part in parts:
                    if os.path.exists(part):
                        os.remove(part)
            if rc != 0:
                print(f"synth: gst-launch-1.0 failed ({rc}) for {video}", file=sys.stderr)
                return rc
    return 0


if __name__ == "__main__":
    sys.exit(main())
