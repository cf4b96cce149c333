"""The chapter's published numbers (Čejka & Liarokapis, "Tackling problems of marker-based
augmented reality under water", Tables 1, 3, 4, 5) and its qualitative findings, checked on
a run's data. Our names: environments env1..env4, the enhancer presets and detectors of
pipelines/experiments/chapter.toml."""

ENVS = ("env1", "env2", "env3", "env4")

# Tables 3 (ARUco) and 4 (AprilTag): markers found per environment, by enhancer preset.
ROWS = ("original", "clahe2", "clahe4", "clahe6", "deblur1", "deblur4", "wb0_100", "wb3_97", "mbwb0_100", "mbwb3_97")
ROW_TITLES = {"original": "original", "clahe2": "CLAHE 2", "clahe4": "CLAHE 4", "clahe6": "CLAHE 6",
              "deblur1": "deblur w1", "deblur4": "deblur w4", "wb0_100": "WB 0/100", "wb3_97": "WB 3/97",
              "mbwb0_100": "MBUWWB 0/100", "mbwb3_97": "MBUWWB 3/97"}
TABLE3 = {
    "original": (5338, 512, 5847, 9925), "clahe2": (5670, 3904, 5405, 8227), "clahe4": (5541, 4916, 4801, 7276),
    "clahe6": (5399, 5010, 4190, 7057), "deblur1": (5696, 1852, 6033, 10105), "deblur4": (5804, 4622, 6050, 10372),
    "wb0_100": (5557, 3603, 6053, 9988), "wb3_97": (5668, 5159, 5950, 9558), "mbwb0_100": (5781, 5842, 6094, 10026),
    "mbwb3_97": (5787, 6351, 6069, 10085),
}
TABLE4 = {
    "original": (5925, 6884, 5775, 9141), "clahe2": (5868, 7032, 5552, 8119), "clahe4": (5667, 6679, 4974, 6655),
    "clahe6": (5381, 6186, 4362, 6326), "deblur1": (5850, 6652, 5781, 9351), "deblur4": (5474, 5542, 5847, 9526),
    "wb0_100": (5922, 6873, 5648, 9091), "wb3_97": (5479, 6476, 5597, 8769), "mbwb0_100": (5925, 6914, 5705, 9067),
    "mbwb3_97": (5887, 6695, 5697, 8925),
}
# Table 1, env1, ARUco after each enhancer with its best parameters: markers found.
TABLE1_ENV1 = {"original": 4811, "fusion": 4611, "bcp": 5097, "gaussian": 4795, "median": 4515, "bilateral": 4818,
               "histeq": 4238, "clahe2": 5120, "wb3_97": 5264, "deblur19": 5249}
# Table 5 (Baiae, FullHD): (enhancer, detector) -> (markers, ms per frame).
TABLE5 = {("original", "aruco"): (14457, 75.7), ("mbwb3_97", "aruco"): (19398, 45.2),
          ("original", "uwaruco"): (20145, 62.9), ("original", "aruco3"): (12589, 2.4),
          ("original", "apriltag"): (20082, 323.0)}
TABLE5_TITLES = {("original", "aruco"): "ARUco", ("mbwb3_97", "aruco"): "ARUco + MBUWWB",
                 ("original", "uwaruco"): "UWARUco", ("original", "aruco3"): "ARUco3",
                 ("original", "apriltag"): "AprilTag"}


class Unknown(Exception):
    """A finding needs a count that is missing or from a failed run."""


# The input of the chapter's Table 5 (Baiae, FullHD). Not Table 3's env2 video: in Table 5's
# ARUco finds 14,457 markers and AprilTag 20,082 (72 %), in env2's 512 and 6,884 (7 %), so it is
# another, clearer dive at the site. Ours: env2's site (the Baiae board on its mosaic floor, the
# same camera and approach) in water half as turbid (turbidity 0.3), the experiments' input
# 'baiae' (docs/uwscenesrc.md, Calibration).
BAIAE = "baiae"
# Finding 10's enhancers: the first test's (Table 1, Figure 3) algorithms with their best parameters.
FIGURE3 = ("gaussian", "median", "bilateral", "histeq", "clahe2", "wb3_97", "mbwb3_97", "deblur19", "fusion", "bcp")
FINDINGS = (
    (1, "env2: ARUco on the original < 15 % of AprilTag"),
    (2, "env2: every enhancer at least triples ARUco's count"),
    (3, "env2: MBUWWB 3/97 is ARUco's best enhancer"),
    (4, "env1, env3, env4: every enhancer within -30 % .. +10 % of ARUco's original"),
    (5, "CLAHE 2 raises ARUco's count in env1 and env2, lowers it in env3 and env4"),
    (6, "MBUWWB 3/97 >= WB 3/97 for ARUco in every environment"),
    (7, "AprilTag on the original within 5 % of its best enhanced result in every environment"),
    (8, "CLAHE 6 lowers AprilTag's count in every environment"),
    (9, "Baiae (Table 5): UWARUco >= 0.95 x AprilTag, ARUco + MBUWWB > ARUco > ARUco3"),
    (10, "env1 over time (Figure 3): enhancers gain most in the far frames, the counts converge near"),
)


def ratio(a, b):
    return a / b if b else float("nan")


def times(a, b):
    """'3.10x', or what a ratio to zero is."""
    if b:
        return f"{a / b:.2f}x"
    return "n/a: 0 of 0" if not a else "∞: from 0"


def findings(count, per_frame=None):
    """The ten findings of issue 18, with its thresholds: [(n, text, verdict, evidence)], verdict
    'held', 'not held' or 'cannot tell'. count(input, enhancer, detector) -> markers found, every
    detection as the chapter counts them (raises Unknown); per_frame(input, enhancer, detector) ->
    markers found per frame in frame order (raises Unknown; finding 10 only). Findings 2-4 and 7
    take the enhancers of the chapter's Tables 3 and 4 (ROWS), finding 10 FIGURE3, finding 9 the
    Baiae site (BAIAE)."""
    enh = ROWS[1:]
    a = lambda i, e: count(i, e, "aruco")
    t = lambda i, e: count(i, e, "apriltag")

    def f1():
        o, at = a("env2", "original"), t("env2", "original")
        return o < 0.15 * at, f"ARUco {o}, AprilTag {at} ({ratio(o, at):.1%})"

    def f2():
        o = a("env2", "original")
        got = {e: a("env2", e) for e in enh}
        low = min(got, key=got.get)
        return all(v >= 3 * o for v in got.values()), (
            f"original {o}; lowest {low} {got[low]} ({times(got[low], o)}); " +
            ", ".join(f"{e} {v}" for e, v in got.items()))

    def f3():
        got = {e: a("env2", e) for e in enh}
        other = max((e for e in enh if e != "mbwb3_97"), key=got.get)
        return got["mbwb3_97"] >= max(got.values()), f"mbwb3_97 {got['mbwb3_97']}; best other {other} {got[other]}"

    def f4():
        ok, ev = True, []
        for i in ("env1", "env3", "env4"):
            o = a(i, "original")
            got = {e: a(i, e) for e in enh}
            lo, hi = min(got, key=got.get), max(got, key=got.get)
            ok &= all(0.7 * o <= v <= 1.1 * o for v in got.values())
            ev.append(f"{i} original {o}, {ratio(got[lo], o) - 1:+.0%} ({lo}) .. {ratio(got[hi], o) - 1:+.0%} ({hi})")
        return ok, "; ".join(ev)

    def f5():
        r = {i: (a(i, "original"), a(i, "clahe2")) for i in ENVS}
        ok = all(r[i][1] > r[i][0] for i in ("env1", "env2")) and all(r[i][1] < r[i][0] for i in ("env3", "env4"))
        return ok, ", ".join(f"{i} {o} -> {c}" for i, (o, c) in r.items())

    def f6():
        r = {i: (a(i, "mbwb3_97"), a(i, "wb3_97")) for i in ENVS}
        return all(m >= w for m, w in r.values()), ", ".join(f"{i} {m} vs {w}" for i, (m, w) in r.items())

    def f7():
        ok, ev = True, []
        for i in ENVS:
            o = t(i, "original")
            got = {e: t(i, e) for e in enh}
            best = max(got, key=got.get)
            ok &= o >= 0.95 * got[best]
            ev.append(f"{i} {o} vs {best} {got[best]}")
        return ok, ", ".join(ev)

    def f8():
        r = {i: (t(i, "original"), t(i, "clahe6")) for i in ENVS}
        return all(c < o for o, c in r.values()), ", ".join(f"{i} {o} -> {c}" for i, (o, c) in r.items())

    def f9():
        i = BAIAE
        uw, at = count(i, "original", "uwaruco"), t(i, "original")
        am, ar, a3 = a(i, "mbwb3_97"), a(i, "original"), count(i, "original", "aruco3")
        return uw >= 0.95 * at and am > ar > a3, (
            f"{i}: UWARUco {uw}, AprilTag {at} ({ratio(uw, at):.2f}x), ARUco + MBUWWB {am}, ARUco {ar}, ARUco3 {a3}")

    def f10():
        if per_frame is None:
            raise Unknown("no per-frame counts")
        base = per_frame("env1", "original", "aruco")
        if len(base) < 3:
            raise Unknown(f"env1 has {len(base)} frames, fewer than three")
        k = max(1, len(base) // 3)
        far = near = 0.0
        for e in FIGURE3:
            pf = per_frame("env1", e, "aruco")
            far += sum(pf[:k]) - sum(base[:k])
            near += sum(pf[-k:]) - sum(base[-k:])
        gf, gn, nb = far / len(FIGURE3), near / len(FIGURE3), sum(base[-k:])
        return gf > gn and abs(gn) <= 0.1 * max(nb, 1), (
            f"mean gain of the {len(FIGURE3)} enhancers: first third {gf:+.1f} markers, last third {gn:+.1f} "
            f"(the original finds {sum(base[:k])} and {nb} there)")

    out = []
    for (n, text), fn in zip(FINDINGS, (f1, f2, f3, f4, f5, f6, f7, f8, f9, f10)):
        try:
            ok, evidence = fn()
            out.append((n, text, "held" if ok else "not held", evidence))
        except Unknown as e:
            out.append((n, text, "cannot tell", str(e)))
    return out
