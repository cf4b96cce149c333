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


def ratio(a, b):
    return a / b if b else float("nan")


def times(a, b):
    """'3.10x', or what a ratio to zero is."""
    if b:
        return f"{a / b:.2f}x"
    return "n/a: 0 of 0" if not a else "∞: from 0"


def findings(count, table5):
    """[(finding, verdict, evidence)]: verdict 'held', 'not held' or 'cannot tell'.
    count(input, enhancer, detector) -> markers found (raises Unknown);
    table5(enhancer, detector) -> (markers, ms per frame) pooled over the inputs (raises Unknown)."""
    out = []

    def check(text, fn):
        try:
            ok, evidence = fn()
            out.append((text, "held" if ok else "not held", evidence))
        except Unknown as e:
            out.append((text, "cannot tell", str(e)))

    def env2_triples():
        base = count("env2", "original", "aruco")
        got = {e: count("env2", e, "aruco") for e in ROWS[1:]}
        worst = min(got, key=got.get)
        best = max(got, key=got.get)
        ok = all(v >= 3 * base for v in got.values()) and got["mbwb3_97"] >= max(got.values())
        return ok, (f"original {base}; lowest {worst} {got[worst]} ({times(got[worst], base)}); "
                    f"best {best} {got[best]}; mbwb3_97 {got['mbwb3_97']}")
    check("env2: every enhancer at least triples ARUco's count, and MBUWWB 3/97 is the best", env2_triples)

    def env2_apriltag():
        a, t = count("env2", "original", "aruco"), count("env2", "original", "apriltag")
        return t > 5 * a, f"AprilTag {t}, ARUco {a} ({times(t, a)})"
    check("env2: AprilTag on the original video finds more than 5x what ARUco finds", env2_apriltag)

    def clahe2():
        r = {e: (count(e, "clahe2", "aruco"), count(e, "original", "aruco")) for e in ENVS}
        ok = r["env1"][0] > r["env1"][1] and r["env2"][0] > r["env2"][1] and \
            r["env3"][0] < r["env3"][1] and r["env4"][0] < r["env4"][1]
        return ok, "; ".join(f"{e} {c} vs {o}" for e, (c, o) in r.items())
    check("CLAHE 2 raises ARUco's count in env1 and env2 and lowers it in env3 and env4", clahe2)

    def mbwb():
        r = {e: (count(e, "mbwb3_97", "aruco"), count(e, "wb3_97", "aruco")) for e in ENVS}
        return all(m >= w for m, w in r.values()), "; ".join(f"{e} {m} vs {w}" for e, (m, w) in r.items())
    check("MBUWWB 3/97 >= WB 3/97 (ARUco) in every environment", mbwb)

    def clahe6():
        r = {e: (count(e, "clahe6", "apriltag"), count(e, "original", "apriltag")) for e in ENVS}
        return all(c < o for c, o in r.values()), "; ".join(f"{e} {c} vs {o}" for e, (c, o) in r.items())
    check("CLAHE 6 lowers AprilTag's count in every environment", clahe6)

    def order():
        m = {k: table5(*k)[0] for k in TABLE5}
        uw, at = m[("original", "uwaruco")], m[("original", "apriltag")]
        close = abs(uw - at) <= 0.1 * max(uw, at)
        lower = min(uw, at)
        ok = close and lower > m[("mbwb3_97", "aruco")] > m[("original", "aruco")] > m[("original", "aruco3")]
        return ok, ", ".join(f"{TABLE5_TITLES[k]} {v}" for k, v in m.items())
    check("Table 5 markers: UWARUco ≈ AprilTag (within 10 %) > ARUco + MBUWWB > ARUco > ARUco3", order)

    def speed():
        ms = {k: table5(*k)[1] for k in TABLE5}
        ok = min(ms, key=ms.get) == ("original", "aruco3") and max(ms, key=ms.get) == ("original", "apriltag")
        return ok, ", ".join(f"{TABLE5_TITLES[k]} {v:.1f} ms" for k, v in ms.items())
    check("Table 5 time: ARUco3 is the fastest, AprilTag the slowest", speed)
    return out
