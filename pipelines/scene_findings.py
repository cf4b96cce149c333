#!/usr/bin/python3
"""The ten findings of issue 18 (the chapter's qualitative results), checked on scored runs.

    /usr/bin/python3 pipelines/scene_findings.py OUT     (OUT: `./uwar score quick.toml --out OUT`)

prints the findings table (held / not held / cannot tell, with the numbers) from OUT/runs/*.json.
The findings and their thresholds are uwbench.chapter.findings, the code the scorer's report
marks them with; the calibration harness (scene_calibrate.py) checks them with it too.
"Markers found" is what the chapter counts: every detection, as the scorer's Tables 3/4.
Finding 9 (Table 5) is checked on the Baiae input (chapter.BAIAE: env2's site in clearer water).
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uwbench import chapter  # noqa: E402

ENVS = chapter.ENVS + (chapter.BAIAE,)


def findings(found, per_frame, envs=ENVS):
    """chapter.findings on plain lookups: found(env, enh, det) -> markers found, per_frame(env, enh,
    det) -> markers per frame; an input outside envs or a missing run makes its findings 'cannot tell'."""
    def guard(fn):
        def g(i, e, d):
            if i not in envs:
                raise chapter.Unknown(f"{i} is not among the inputs")
            try:
                return fn(i, e, d)
            except KeyError:
                raise chapter.Unknown(f"no run {i}/{e}/{d}") from None
        return g
    return chapter.findings(guard(found), guard(per_frame))


def timing(ms, envs=ENVS):
    """The chapter's timing (Table 5, Baiae): ARUco + MBUWWB less time per frame than ARUco alone,
    on chapter.BAIAE (none when it is not among envs or lacks one of the runs)."""
    rows = []
    for name, es in ((chapter.BAIAE, [chapter.BAIAE]),):
        if not all(e in envs for e in es):
            continue
        def per(x, d):
            fr = sum(ms(e, x, d)[0] for e in es)
            return sum(ms(e, x, d)[1] for e in es) / max(fr, 1)
        try:
            rows.append((name, per("original", "aruco"), per("mbwb3_97", "aruco"), per("original", "aruco3"),
                         per("original", "uwaruco"), per("original", "apriltag")))
        except KeyError:
            continue
    return rows


def from_scorer(out):
    R = {}
    for p in glob.glob(os.path.join(out, "runs", "*.json")):
        if p.endswith(".failed.json"):
            continue
        r = json.load(open(p))
        R[(r["input"], r["enhancer"], r["detector"])] = r
    found = lambda e, x, d: R[(e, x, d)]["summary"]["markers_found"]
    per_frame = lambda e, x, d: [len(f["markers"]) for f in sorted(R[(e, x, d)]["frames"], key=lambda f: f["frame"])]

    def ms(e, x, d):
        fr = R[(e, x, d)]["frames"]
        return len(fr), sum(v for f in fr for k, v in f.get("times_us", {}).items()
                            if k == "det" or k.startswith("enh")) / 1000.0
    return found, per_frame, ms


def print_table(rows, tim):
    print("| # | finding | held? | numbers |\n|---|---|---|---|")
    for n, text, verdict, ev in rows:
        print(f"| {n} | {text} | {verdict} | {ev} |")
    print(f"\nheld: {sum(v == 'held' for _, _, v, _ in rows)} of {len(rows)}")
    print("\n| inputs | ARUco ms/frame | MBUWWB 3/97 + ARUco | ARUco3 | UWARUco | AprilTag |\n|---|---|---|---|---|---|")
    for name, *v in tim:
        print(f"| {name} | " + " | ".join(f"{x:.1f}" for x in v) + " |")


if __name__ == "__main__":
    f, pf, ms = from_scorer(sys.argv[1])
    print_table(findings(f, pf), timing(ms))
