"""The scorer's uwauto table (pipelines/uwbench/report.py auto_tables, docs/uwauto.md): per input and
detector, uwauto against every fixed enhancer and the best of them, and whether issue 17's target
(at least 0.99 of the best fixed's true markers at a precision of at least 0.995) is met."""
from types import SimpleNamespace

from uwbench.report import auto_tables


def run_of(tp, fp):
    """A run whose one frame holds tp true and fp false detections (of tp + 2 truth markers)."""
    return {"frames": [{"frame": 0, "truth": {"tp": tp, "fp": fp, "misses": 2}}], "summary": {}}


def test_the_auto_table_shows_every_fixed_enhancer_the_best_and_whether_the_target_is_met():
    exp = SimpleNamespace(enhancers={"original": "none", "clahe2": "clahe clip-limit=2", "auto": "auto"})
    g = SimpleNamespace(name="auto", inputs=["env1", "env2", "env3"], detectors=["uwaruco"],
                        enhancers=["original", "clahe2", "auto"])
    counts = {  # input -> enhancer -> (tp, fp)
        "env1": {"original": (100, 0), "clahe2": (120, 0), "auto": (119, 0)},   # 0.992 of clahe2: met
        "env2": {"original": (100, 0), "clahe2": (120, 0), "auto": (110, 0)},   # 0.917: not met
        "env3": {"original": (200, 0), "clahe2": (150, 0), "auto": (200, 2)},   # precision 0.990: not met
    }
    tables = auto_tables(exp, g, lambda i, e, d: run_of(*counts[i][e]))
    assert len(tables) == 1
    t = tables[0]
    assert t.header[:4] == ["input", "detector", "original", "clahe2"]
    col = {h: k for k, h in enumerate(t.header)}
    rows = {r[0]: r for r in t.rows}
    assert rows["env1"][col["best fixed"]] == "clahe2" and rows["env1"][col["best tp"]] == 120
    assert rows["env1"][col["auto tp"]] == 119
    assert abs(rows["env1"][col["auto / best"]] - 119 / 120) < 1e-9
    assert [rows[i][col["target met"]] for i in ("env1", "env2", "env3")] == ["yes", "no", "no"]
    assert rows["env3"][col["best fixed"]] == "original"
    assert "0.995" in t.note
