#!/usr/bin/python3
"""The ten findings of issue 18 (the chapter's qualitative results), checked on scored runs.

    /usr/bin/python3 pipelines/scene_findings.py OUT     (OUT: `./uwar score quick.toml --out OUT`)

prints the findings table (held / not held, with the numbers) from OUT/runs/*.json; the
calibration harness (scene_calibrate.py) checks the same findings with the same code.
"Markers found" is what the chapter counts: every detection, as the scorer's Tables 3/4.

The enhancers of findings 2-4 and 7 are the rows of the chapter's Tables 3 and 4 (CLAHE 2/4/6,
deblurring w1/w4, WB and MBUWWB 0/100 and 3/97); finding 10 is Figure 3's first test (the nine
algorithms). Finding 9 (Table 5) is checked on env2, the Baiae board, and on the four inputs
pooled as the scorer's Table 5 pools them.
"""
import glob
import json
import os
import sys

ENVS = ("env1", "env2", "env3", "env4")
TABLE3 = ["clahe2", "clahe4", "clahe6", "deblur1", "deblur4", "wb0_100", "wb3_97", "mbwb0_100", "mbwb3_97"]
FIRST = ["gaussian", "median", "bilateral", "histeq", "clahe2", "wb3_97", "mbwb3_97", "deblur19", "fusion", "bcp"]


def findings(found, per_frame, ms, envs=ENVS):
    """[(n, text, held, evidence)]. found(env, enh, det) -> markers found; per_frame(env, enh,
    det) -> markers per frame; ms(env, enh, det) -> (frames, total ms) of the enhancer and detector."""
    a = lambda e, x: found(e, x, "aruco")
    t = lambda e, x: found(e, x, "apriltag")
    out = []
    add = lambda *r: out.append(r)
    if "env2" in envs:
        o, at = a("env2", "original"), t("env2", "original")
        add(1, "env2: ARUco on the original < 15 % of AprilTag", o < 0.15 * at,
            f"ARUco {o}, AprilTag {at} ({o / max(at, 1):.1%})")
        r = {x: a("env2", x) / max(o, 1) for x in TABLE3}
        low = min(r, key=r.get)
        add(2, "env2: every enhancer at least triples ARUco's count", all(a("env2", x) >= 3 * o for x in TABLE3),
            f"original {o}; lowest {low} x{r[low]:.1f}; " + ", ".join(f"{x} {a('env2', x)}" for x in TABLE3))
        best = max(TABLE3, key=lambda x: a("env2", x))
        add(3, "env2: MBUWWB 3/97 is ARUco's best enhancer", a("env2", "mbwb3_97") >= a("env2", best),
            f"mbwb3_97 {a('env2', 'mbwb3_97')}; best other "
            f"{max((x for x in TABLE3 if x != 'mbwb3_97'), key=lambda x: a('env2', x))} "
            f"{max(a('env2', x) for x in TABLE3 if x != 'mbwb3_97')}")
    o3 = [e for e in ("env1", "env3", "env4") if e in envs]
    span = {e: (min(a(e, x) for x in TABLE3) / max(a(e, "original"), 1) - 1,
                max(a(e, x) for x in TABLE3) / max(a(e, "original"), 1) - 1) for e in o3}
    add(4, "env1, env3, env4: every enhancer within -30 % .. +10 % of ARUco's original",
        all(0.7 * a(e, "original") <= a(e, x) <= 1.1 * a(e, "original") for e in o3 for x in TABLE3),
        "; ".join(f"{e} original {a(e, 'original')}, {lo:+.0%} ({min(TABLE3, key=lambda x: a(e, x))}) .. "
                  f"{hi:+.0%} ({max(TABLE3, key=lambda x: a(e, x))})" for e, (lo, hi) in span.items()))
    up, down = [e for e in ("env1", "env2") if e in envs], [e for e in ("env3", "env4") if e in envs]
    add(5, "CLAHE 2 raises ARUco's count in env1 and env2, lowers it in env3 and env4",
        all(a(e, "clahe2") > a(e, "original") for e in up) and all(a(e, "clahe2") < a(e, "original") for e in down),
        ", ".join(f"{e} {a(e, 'original')} -> {a(e, 'clahe2')}" for e in envs))
    add(6, "MBUWWB 3/97 >= WB 3/97 for ARUco in every environment",
        all(a(e, "mbwb3_97") >= a(e, "wb3_97") for e in envs),
        ", ".join(f"{e} {a(e, 'mbwb3_97')} vs {a(e, 'wb3_97')}" for e in envs))
    add(7, "AprilTag on the original within 5 % of its best enhanced result everywhere",
        all(t(e, "original") >= 0.95 * max(t(e, x) for x in TABLE3) for e in envs),
        ", ".join(f"{e} {t(e, 'original')} vs {max(TABLE3, key=lambda x: t(e, x))} {max(t(e, x) for x in TABLE3)}"
                  for e in envs))
    add(8, "CLAHE 6 lowers AprilTag's count in every environment",
        all(t(e, "clahe6") < t(e, "original") for e in envs),
        ", ".join(f"{e} {t(e, 'original')} -> {t(e, 'clahe6')}" for e in envs))

    def order(es):
        m = lambda x, d: sum(found(e, x, d) for e in es)
        u, ap, am, ar, a3 = (m("original", "uwaruco"), m("original", "apriltag"), m("mbwb3_97", "aruco"),
                             m("original", "aruco"), m("original", "aruco3"))
        return (u >= 0.95 * ap and am > ar > a3,
                f"UWARUco {u}, AprilTag {ap}, ARUco+MBUWWB {am}, ARUco {ar}, ARUco3 {a3}")
    if "env2" in envs:
        h2, ev2 = order(["env2"])
        hp, evp = order(envs)
        add(9, "Baiae (Table 5): UWARUco >= 0.95 x AprilTag, ARUco + MBUWWB > ARUco > ARUco3", h2,
            f"env2: {ev2} | the {len(envs)} inputs pooled (the scorer's Table 5): {evp}, "
            f"{'held' if hp else 'not held'}")
    if "env1" in envs:
        base = per_frame("env1", "original", "aruco")
        n = len(base)
        k = max(1, n // 3)
        far = {x: sum(per_frame("env1", x, "aruco")[:k]) - sum(base[:k]) for x in FIRST}
        near = {x: sum(per_frame("env1", x, "aruco")[-k:]) - sum(base[-k:]) for x in FIRST}
        gf, gn = sum(far.values()) / len(FIRST), sum(near.values()) / len(FIRST)
        nb = sum(base[-k:])
        add(10, "env1 over time: enhancers gain most in the far frames, the counts converge near",
            gf > gn and abs(gn) <= 0.1 * max(nb, 1),
            f"mean gain of the {len(FIRST)} enhancers: first third {gf:+.1f} markers, last third {gn:+.1f} "
            f"(original finds {sum(base[:k])} and {nb} there)")
    return out


def timing(ms, envs=ENVS):
    """The chapter's timing: ARUco + MBUWWB less time per frame than ARUco alone (env2, and pooled)."""
    rows = []
    for name, es in (("env2", ["env2"]), ("pooled", list(envs))):
        if not all(e in envs for e in es):
            continue
        def per(x, d):
            fr = sum(ms(e, x, d)[0] for e in es)
            return sum(ms(e, x, d)[1] for e in es) / max(fr, 1)
        rows.append((name, per("original", "aruco"), per("mbwb3_97", "aruco"), per("original", "aruco3"),
                     per("original", "uwaruco"), per("original", "apriltag")))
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
    for n, text, held, ev in rows:
        print(f"| {n} | {text} | {'held' if held else 'not held'} | {ev} |")
    print(f"\nheld: {sum(bool(r[2]) for r in rows)} of {len(rows)}")
    print("\n| inputs | ARUco ms/frame | MBUWWB 3/97 + ARUco | ARUco3 | UWARUco | AprilTag |\n|---|---|---|---|---|---|")
    for name, *v in tim:
        print(f"| {name} | " + " | ".join(f"{x:.1f}" for x in v) + " |")


if __name__ == "__main__":
    f, pf, ms = from_scorer(sys.argv[1])
    print_table(findings(f, pf, ms), timing(ms))
