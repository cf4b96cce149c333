"""Per-frame detections of an experiment's fixed-enhancer runs, one file per input x detector,
for bench/auto_replay (uwauto's chooser replayed on them; docs/uwauto.md).

    /usr/bin/python3 pipelines/auto_replay.py RESULTS_DIR OUT_DIR [enhancer=arm ...]

RESULTS_DIR: a ./uwar score --out folder (its runs/*.json). The enhancers map to uwauto's arms
by their presets' names (original=none clahe2=clahe2 clahe4=clahe4 deblur1=deblur1
deblur4=deblur4 wb3_97=wb mbwb3_97=mbwb by default: auto.toml's; uwauto's colour arms are those
elements' code, 3/97; give others as enhancer=arm). Writes OUT_DIR/INPUT__DETECTOR.txt.
"""
import glob
import json
import os
import sys

DEFAULT = {"original": "none", "clahe2": "clahe2", "clahe4": "clahe4", "deblur1": "deblur1", "deblur4": "deblur4",
           "wb3_97": "wb", "mbwb3_97": "mbwb"}


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    results, out = argv[1], argv[2]
    arms = dict(DEFAULT)
    for a in argv[3:]:
        k, _, v = a.partition("=")
        arms[k] = v
    os.makedirs(out, exist_ok=True)
    files = {}
    for path in sorted(glob.glob(os.path.join(results, "runs", "*.json"))):
        run = json.load(open(path))
        if not run.get("ok") or run["enhancer"] not in arms:
            continue
        name = os.path.join(out, "%s__%s.txt" % (run["input"], run["detector"]))
        if name not in files:
            files[name] = open(name, "w")
        f = files[name]
        for fr in run["frames"]:
            t = fr.get("truth") or {}
            ids = [m["id"] for m in fr.get("markers", [])]
            f.write("%s %d %d %d %d %s\n" % (arms[run["enhancer"]], fr["frame"], t.get("tp", 0), t.get("fp", 0),
                                             len(ids), " ".join(map(str, ids))))
    for f in files.values():
        f.close()
    print("\n".join(sorted(files)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
