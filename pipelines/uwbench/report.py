"""Tables and figures from the per-frame logs, in the chapter's forms, written as
report.md, a self-contained report.html and one CSV per table. A failed run is a mark
(FAILED), never a number, in every table it feeds."""
import base64
import csv
import html
import io
import math
import os
import re

from uwbench import chapter, files
from uwbench.match import load_truth

PIPELINE_ELEMENT = re.compile(r"^(enh\d+|det)$")  # the names experiment.pipeline gives
SIZE_BINS = [0, 8, 16, 24, 32, 48, 64, 96, 128, 192, 256, math.inf]


class _Failed:
    """A table cell whose run failed."""
    csv = "failed"
    md = "✗ failed"

    def __repr__(self):
        return "FAILED"


FAILED = _Failed()


def label(enh, det):
    return f"{enh} + {det}"


def found_set(frame):
    return {(m["family"], m["id"]) for m in frame["markers"]}


def frame_ms(frame):
    return sum(v for k, v in frame.get("times_us", {}).items() if PIPELINE_ELEMENT.match(k)) / 1000.0


def attach_truth(exp, results, truths=None):
    """Scores runs of inputs with a truth file (files, frames) the way the runner scores
    synthetic ones; truth of frames that never reached the sink counts as misses."""
    from uwbench.runner import score_truth
    truths = dict(truths or {})
    for r in results.values():
        inp = exp.inputs.get(r.get("input"))
        if inp is None or not inp.truth or "lost_truth" in r:
            continue
        if inp.name not in truths:
            truths[inp.name] = load_truth(inp.truth)
        r["lost_truth"] = score_truth(r["frames"], truths[inp.name], exp.match_distance)


def truth_frames(r):
    return [f for f in r["frames"] if "truth" in f] + list(r.get("lost_truth", []))


def truth_totals(r):
    frames = truth_frames(r)
    if not frames:
        return None
    tp = sum(f["truth"]["tp"] for f in frames)
    fp = sum(f["truth"]["fp"] for f in frames)
    misses = sum(f["truth"]["misses"] for f in frames)
    if all("squared_corner_error" in f["truth"] for f in frames):
        n = sum(f["truth"]["n_corners"] for f in frames)
        rmse = math.sqrt(sum(f["truth"]["squared_corner_error"] for f in frames) / n) if n else math.nan
    else:
        rmse = r["summary"].get("corner_rmse", 0.0)
    if tp == 0:  # no matched corner: no error to state (0 would read as perfect corners)
        rmse = math.nan
    return {"frames": len(r["frames"]), "tp": tp, "fp": fp, "misses": misses,
            "recall": tp / (tp + misses) if tp + misses else 0.0,
            "precision": tp / (tp + fp) if tp + fp else 0.0, "corner_rmse": rmse}


class Table:
    def __init__(self, name, title, header, rows, note="", links=None):
        self.name, self.title, self.header, self.rows, self.note = name, title, header, rows, note
        self.links = links or {}   # (row, column) -> run key: report.md links the cell to the run


def fmt(v):
    if v is FAILED:
        return FAILED.md
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def csv_value(v):
    if isinstance(v, float) and math.isnan(v):
        return ""
    return FAILED.csv if v is FAILED else v


class Results:
    """Runs by coordinates: ok results, failures, the key of each."""

    def __init__(self, results, failures):
        self.ok = {(r["input"], r["enhancer"], r["detector"]): r for r in results.values()}
        self.failed = {(r.get("input"), r.get("enhancer"), r.get("detector")): r for r in failures.values()}

    def get(self, i, e, d):
        """The result, FAILED, or None (not run)."""
        if (i, e, d) in self.failed:
            return FAILED
        return self.ok.get((i, e, d))

    def key(self, i, e, d):
        r = self.ok.get((i, e, d)) or self.failed.get((i, e, d))
        return r["key"] if r else None


def build(exp, results, failures=None, truths=None, contention=""):
    """(tables, figures) for every grid; figures are (name, title, png bytes)."""
    attach_truth(exp, results, truths)
    res = Results(results, failures or {})
    tables, figures = [], []
    for g in exp.grids:
        pipes = [(e, d) for e in g.enhancers for d in g.detectors]
        failed_pipe = {p for p in pipes if any(res.get(i, *p) is FAILED for i in g.inputs)}
        if "table1" in g.tables:
            sets = {}
            for p in pipes:
                for i in g.inputs:
                    r = res.get(i, *p)
                    for f in (r["frames"] if r and r is not FAILED else []):
                        sets.setdefault(p, {})[(i, f["frame"])] = found_set(f)
            header = ["pipeline", "found"] + [label(*p) for p in pipes]
            rows = []
            for a in pipes:
                sa = sets.get(a, {})
                if a in failed_pipe:
                    rows.append([label(*a)] + [FAILED] * (1 + len(pipes)))
                    continue
                row = [label(*a), sum(len(s) for s in sa.values())]
                for b in pipes:
                    sb = sets.get(b, {})
                    row.append(FAILED if b in failed_pipe else sum(len(s - sb.get(k, set())) for k, s in sa.items()))
                rows.append(row)
            tables.append(Table(f"table1_{g.name}", f"Table 1 ({g.name}): markers found, and found by the row "
                                "but not by the column (frame by frame, per marker id)", header, rows))
        if "table3" in g.tables:
            for d in g.detectors:
                rows, links = [], {}
                totals = [0] * len(g.enhancers)
                for i in g.inputs:
                    row = [i]
                    for k, e in enumerate(g.enhancers):
                        r = res.get(i, e, d)
                        n = FAILED if r is FAILED else (r["summary"]["markers_found"] if r else "")
                        if n is FAILED or totals[k] is FAILED:
                            totals[k] = FAILED
                        else:
                            totals[k] += n or 0
                        row.append(n)
                        if res.key(i, e, d):
                            links[(len(rows), k + 1)] = res.key(i, e, d)
                    rows.append(row)
                rows.append(["total"] + totals)
                tables.append(Table(f"table3_{g.name}_{d}", f"Tables 3/4 ({g.name}, {d}): markers found per "
                                    "input and enhancer", ["input"] + list(g.enhancers), rows, links=links))
        if "table5" in g.tables:
            rows = []
            for p in pipes:
                if p in failed_pipe:
                    rows.append([label(*p)] + [FAILED] * 4)
                    continue
                rs = [res.get(i, *p) for i in g.inputs if res.get(i, *p)]
                frames = sum(len(r["frames"]) for r in rs)
                markers = sum(len(f["markers"]) for r in rs for f in r["frames"])
                ms = sum(frame_ms(f) for r in rs for f in r["frames"])
                rows.append([label(*p), frames, markers, markers / frames if frames else 0.0,
                             ms / frames if frames else 0.0])
            tables.append(Table(f"table5_{g.name}", f"Table 5 ({g.name}): markers and milliseconds per frame",
                                ["pipeline", "frames", "markers", "markers_per_frame", "cpu_ms_per_frame"], rows,
                                "cpu_ms_per_frame: the enhancers' and the detector's own thread CPU time per frame "
                                "(timing meta with UWAR_TIMING_CLOCK=thread-cpu, OpenCV on one thread; the "
                                "decoder's and the source's time not counted). " + contention))
        if "figure3" in g.tables:
            for i in g.inputs:
                for d in g.detectors:
                    lines = {}
                    for e in g.enhancers:
                        r = res.get(i, e, d)
                        if r and r is not FAILED:
                            lines[e] = [len(f["markers"]) for f in r["frames"]]
                    if lines:
                        figures.append((f"figure3_{g.name}_{i}_{d}",
                                        f"Figure 3 ({g.name}): markers found per frame, {i}, {d}",
                                        plot_lines(lines, "frame", "markers found", f"{i}, {d}")))
        if "truth" in g.tables:
            rows, links = [], {}
            bins = {}
            for i in g.inputs:
                for p in pipes:
                    r = res.get(i, *p)
                    if r is FAILED:
                        if exp.inputs[i].synthetic or exp.inputs[i].truth:
                            links[(len(rows), 1)] = res.key(i, *p)
                            rows.append([i, label(*p)] + [FAILED] * 7)
                        continue
                    t = truth_totals(r) if r else None
                    if not t:
                        continue
                    links[(len(rows), 1)] = r["key"]
                    rows.append([i, label(*p), t["frames"], t["tp"], t["fp"], t["misses"], t["recall"],
                                 t["precision"], t["corner_rmse"]])
                    for f in truth_frames(r):
                        for m in f["truth"].get("markers", []):
                            k = next(b for b in range(len(SIZE_BINS) - 1) if m["size_px"] < SIZE_BINS[b + 1])
                            for who in ((i, label(*p)), ("all", label(*p))):
                                cnt = bins.setdefault(who, {}).setdefault(k, [0, 0])
                                cnt[0] += 1
                                cnt[1] += bool(m["found"])
            if rows:
                tables.append(Table(f"truth_{g.name}", f"Against truth ({g.name}): recall, precision and "
                                    "corner RMSE per input and pipeline",
                                    ["input", "pipeline", "frames", "tp", "fp", "misses", "recall", "precision",
                                     "corner_rmse_px"], rows,
                                    f"A detection matches a truth marker of the same family and id whose corners "
                                    f"are on average within {exp.match_distance:g} px. Truth of frames that never "
                                    f"reached the sink counts as misses.", links=links))
                srows, lines = [], {}
                for (inp, pl), bs in sorted(bins.items(), key=lambda kv: (kv[0][0] == "all", kv[0])):
                    for k in sorted(bs):
                        n, found = bs[k]
                        hi = SIZE_BINS[k + 1]
                        srows.append([inp, pl, f"{SIZE_BINS[k]}-{'' if math.isinf(hi) else hi}", n, found, found / n])
                    if inp == "all":
                        lines[pl] = ([SIZE_BINS[k] for k in sorted(bs)], [bs[k][1] / bs[k][0] for k in sorted(bs)])
                tables.append(Table(f"recall_size_{g.name}", f"Recall against marker size ({g.name}), per input "
                                    "and pooled (all)",
                                    ["input", "pipeline", "size_px", "truth_markers", "found", "recall"], srows,
                                    "size: side of the square with the marker's image area."))
                if lines:
                    figures.append((f"recall_size_{g.name}", f"Recall against marker size in pixels ({g.name}, "
                                    "all inputs)", plot_xy(lines, "marker size (px, bin start)", "recall")))
        if "auto" in g.tables:
            tables.extend(auto_tables(exp, g, lambda i, e, d: (lambda r: r if r and r is not FAILED else None)(res.get(i, e, d))))
        if "ar" in g.tables:
            rows, links = [], {}
            for i in g.inputs:
                for p in pipes:
                    r = res.get(i, *p)
                    if r is FAILED:
                        links[(len(rows), 1)] = res.key(i, *p)
                        rows.append([i, label(*p)] + [FAILED] * 9)
                        continue
                    sm = (r or {}).get("summary", {})
                    if "ar_frames" not in sm:
                        continue
                    links[(len(rows), 1)] = r["key"]
                    rows.append([i, label(*p), sm["recall"], sm["precision"], sm["fp"],
                                 f"{sm['tracked_tp']}/{sm['tracked_fp']}", f"{sm['recovered_tp']}/{sm['recovered_fp']}",
                                 sm["ar_availability"], f"{sm['ar_available_frames']}/{sm['ar_frames']}",
                                 sm["false_pose_frames"], sm["pose_jitter_deg"]])
            if rows:
                tables.append(Table(f"ar_{g.name}", f"AR ({g.name}): the board's pose per input and pipeline, "
                                    "from uwcountsink with the truth in the buffers",
                                    ["input", "pipeline", "recall", "precision", "fp", "tracked_tp_fp",
                                     "recovered_tp_fp", "ar_availability", "ar_frames", "false_pose_frames",
                                     "jitter_deg"], rows,
                                    "AR availability: frames whose board pose is within 2 degrees and 2 % of the "
                                    "distance of the truth, of the frames showing a truth marker; false-pose frames: "
                                    "off by more than 5 degrees or 5 %; jitter: RMS of the frame-to-frame rotation "
                                    "error (docs/uwcountsink.md). Needs a pipeline ending in uwpose "
                                    "calibration=from-truth and a synthetic input with encode=none.", links=links))
    return tables, figures


def auto_tables(exp, g, run):
    """uwauto against every fixed enhancer of the grid and the best of them, per input and
    detector: true markers found, and uwauto's precision (docs/uwauto.md)."""
    autos = [e for e in g.enhancers if exp.enhancers[e].split()[0] == "auto"]
    fixed = [e for e in g.enhancers if e not in autos]
    if not autos or not fixed:
        return []
    rows = []
    for i in g.inputs:
        for d in g.detectors:
            t = {e: truth_totals(run(i, e, d)) if run(i, e, d) else None for e in g.enhancers}
            if any(t[e] is None for e in g.enhancers):
                continue
            best = max(fixed, key=lambda e: t[e]["tp"])
            for a in autos:
                ratio = t[a]["tp"] / t[best]["tp"] if t[best]["tp"] else None
                met = "—" if ratio is None else ("yes" if ratio >= 0.99 and t[a]["precision"] >= 0.995 else "no")
                rows.append([i, d] + [t[e]["tp"] for e in fixed] + [best, t[best]["tp"], t[a]["tp"],
                             ratio if ratio is not None else math.nan, t[a]["recall"],
                             t[a]["precision"], t[best]["precision"], met])
    if not rows:
        return []
    return [Table(f"auto_{g.name}", f"uwauto against the fixed enhancers ({g.name}): true markers found",
                  ["input", "detector"] + fixed + ["best fixed", "best tp", "auto tp", "auto / best",
                                                   "auto recall", "auto precision", "best precision", "target met"],
                  rows,
                  "best fixed: the fixed enhancer of the grid that found the most true markers for that input "
                  "and detector. target met: uwauto finds at least 0.99 of the best fixed's true markers at a "
                  "precision of at least 0.995 (issue 17's target; — when no fixed enhancer finds any).")]


# ------------------------------------------------------------------ the chapter beside ours

def chapter_tables(exp, results, failures):
    """The chapter's Tables 1, 3, 4, 5 beside ours as ratios to each environment's original
    count, and issue 18's ten findings marked held / not held / cannot tell (chapter.findings).
    Returns (tables, findings)."""
    res = Results(results, failures)

    def count(i, e, d):
        if i not in exp.inputs or e not in exp.enhancers or d not in exp.detectors:
            raise chapter.Unknown(f"{i}/{e}/{d} is not in the experiment")
        r = res.get(i, e, d)
        if r is FAILED:
            raise chapter.Unknown(f"run {i}/{e}/{d} failed")
        if r is None:
            raise chapter.Unknown(f"run {i}/{e}/{d} was not run")
        return r["summary"]["markers_found"]

    def per_frame(i, e, d):
        count(i, e, d)  # the same checks
        return [len(f["markers"]) for f in sorted(res.get(i, e, d)["frames"], key=lambda f: f["frame"])]

    def table5(e, d):
        # The chapter's Table 5 is one site's video (Baiae): ours is chapter.BAIAE's.
        rs = []
        for i in (chapter.BAIAE,):
            r = res.get(i, e, d)
            if r is FAILED or r is None:
                raise chapter.Unknown(f"run {i}/{e}/{d} {'failed' if r is FAILED else 'was not run'}")
            rs.append(r)
        frames = sum(len(r["frames"]) for r in rs)
        return (sum(len(f["markers"]) for r in rs for f in r["frames"]),
                sum(frame_ms(f) for r in rs for f in r["frames"]) / max(1, frames))

    def ours_ratio(i, e, d):
        try:
            return count(i, e, d) / count(i, "original", d) if count(i, "original", d) else float("nan")
        except chapter.Unknown:
            return FAILED if (res.get(i, e, d) is FAILED or res.get(i, "original", d) is FAILED) else float("nan")

    tables = []
    for d, pub, title in (("aruco", chapter.TABLE3, "Table 3 (ARUco)"), ("apriltag", chapter.TABLE4, "Table 4 (AprilTag)")):
        rows = []
        for e in chapter.ROWS:
            row = [chapter.ROW_TITLES[e]]
            for k, i in enumerate(chapter.ENVS):
                row += [ours_ratio(i, e, d), pub[e][k] / pub["original"][k]]
            rows.append(row)
        header = ["enhancer"] + [f"{i} {w}" for i in chapter.ENVS for w in ("ours", "chapter")]
        tables.append(Table(f"chapter_{d}", f"The chapter's {title} beside ours: markers found as a ratio to "
                            "the environment's original video", header, rows))
    rows = []
    for e, pubn in chapter.TABLE1_ENV1.items():
        rows.append([e, ours_ratio("env1", e, "aruco"), pubn / chapter.TABLE1_ENV1["original"]])
    tables.append(Table("chapter_table1", "The chapter's Table 1 (env1, ARUco after each enhancer) beside ours: "
                        "markers found as a ratio to the original video", ["enhancer", "ours", "chapter"], rows))
    rows = []
    base_pub = chapter.TABLE5[("original", "aruco")]
    try:
        base = table5("original", "aruco")
    except chapter.Unknown:
        base = None
    for k, (pm, pms) in chapter.TABLE5.items():
        try:
            m, ms = table5(*k)
            mr = m / base[0] if base and base[0] else float("nan")
            msr = ms / base[1] if base and base[1] else float("nan")
        except chapter.Unknown:
            failed = res.get(chapter.BAIAE, *k) is FAILED
            m = ms = mr = msr = FAILED if failed else float("nan")
        rows.append([chapter.TABLE5_TITLES[k], mr, pm / base_pub[0], ms, pms, msr, pms / base_pub[1]])
    tables.append(Table("chapter_table5", f"The chapter's Table 5 (Baiae, FullHD) beside ours ({chapter.BAIAE}, the "
                        "Baiae board): markers as a ratio to ARUco's, ms per frame and its ratio to ARUco's",
                        ["pipeline", "markers ours", "markers chapter", "ms ours", "ms chapter", "ms ratio ours",
                         "ms ratio chapter"], rows,
                        "Our ms are the elements' thread CPU time per frame on this machine (see Table 5); the "
                        "chapter's were measured on its own hardware."))
    return tables, chapter.findings(count, per_frame)


def _figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt, plt.figure(figsize=(8, 4.5), dpi=100)


def _png(plt, fig):
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def plot_lines(lines, xlabel, ylabel, title):
    plt, fig = _figure()
    ax = fig.add_subplot(111)
    for name, ys in lines.items():
        ax.plot(range(len(ys)), ys, label=name, linewidth=1)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.legend(fontsize="small", ncol=2)
    return _png(plt, fig)


def plot_xy(lines, xlabel, ylabel):
    plt, fig = _figure()
    ax = fig.add_subplot(111)
    for name, (xs, ys) in lines.items():
        ax.plot(xs, ys, marker="o", label=name, linewidth=1)
    ax.set(xlabel=xlabel, ylabel=ylabel, ylim=(-0.02, 1.02))
    ax.legend(fontsize="small", ncol=2)
    return _png(plt, fig)


def run_page(r):
    """runs/<key>.md: one run's launch line, outcome and log."""
    lines = [f"# Run {r.get('input')} / {r.get('enhancer')} / {r.get('detector')}", "",
             f"- key: `{r['key']}`", f"- outcome: {'ok' if r.get('ok') else 'FAILED: ' + str(r.get('error'))}",
             f"- host {r.get('host')}, pid {r.get('pid')}, {r.get('seconds')} s running"
             f" (+{r.get('render_seconds', 0)} s rendering its input), load average at start {r.get('loadavg')}, "
             f"runs at once {r.get('concurrency')}"]
    g = r.get("group")
    if g:
        lines.append(f"- one of {g['runs']} runs of this input in one gst-launch process (the input decoded once, a "
                     f"tee): this run is branch `{g['branch']}` (its elements named `{g['branch']}_det`, `c<N>_enh0`.. "
                     f"there, and back to `det`, `enh0`.. in its times); the process took {g['seconds']} s, "
                     f"{g['cpu_seconds']} s CPU")
    elif r.get("cpu_seconds") is not None:
        lines.append(f"- {r['cpu_seconds']} s CPU (gst-launch-1.0, user + system)")
    if r.get("after_group"):
        lines.append(f"- ran alone after its group did not finish it: {r['after_group']}")
    for w in r.get("warnings") or []:
        lines.append(f"- warning: {w}")
    lines += ["", "Launch line (this run's pipeline, as it runs alone):", "", "```", str(r.get("launch")), "```", ""]
    if r.get("group_launch"):
        lines += ["The process that ran it with the other runs of its group (its branch is "
                  f"`{g['branch']}`):", "", "```", str(r["group_launch"]), "```", ""]
    lines += ["Log (gst-launch-1.0's stdout and stderr):", "", "```", (r.get("log") or "").rstrip(), "```", ""]
    return "\n".join(lines)


def _md_table(t):
    out = ["| " + " | ".join(t.header) + " |", "|" + "---|" * len(t.header)]
    for n, row in enumerate(t.rows):
        cells = []
        for c, v in enumerate(row):
            text = fmt(v)
            key = t.links.get((n, c))
            cells.append(f"[{text}](runs/{key}.md)" if key and text != "" else text)
        out.append("| " + " | ".join(cells) + " |")
    return out


def write(exp, results, failures, out, head=None, reused=(), truths=None, contention=""):
    tables, figures = build(exp, results, failures, truths, contention)
    chapter_part = chapter_tables(exp, results, failures) if exp.chapter else None
    all_tables = (chapter_part[0] if chapter_part else []) + tables  # the comparison first, under the findings
    for t in all_tables:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(t.header)
        w.writerows([[csv_value(v) for v in row] for row in t.rows])
        files.write_text(os.path.join(out, t.name + ".csv"), buf.getvalue())
    for name, _, png in figures:
        files.write_bytes(os.path.join(out, name + ".png"), png)
    for r in list(results.values()) + list(failures.values()):
        page = os.path.join(out, "runs", r["key"] + ".md")
        if not os.path.exists(page):
            files.write_text(page, run_page(r))
    head = head or {}
    md = [f"# uwbench report: {exp.name}", "",
          f"Experiment `{exp.path}` (sha256 `{exp.digest[:16]}`): {len(results)} runs done, {len(failures)} failed; "
          f"{len(reused)} of the done runs reused from an earlier invocation.", ""]
    if head:
        md += ["## Provenance", ""] + [f"- {k}: {v}" for k, v in head.items()] + [""]
    if failures:
        md += ["## Failed runs (retried on the next start)", ""]
        md += [f"- [{f.get('input')} / {f.get('enhancer')} / {f.get('detector')}](runs/{k}.md): {f.get('error')}"
               for k, f in sorted(failures.items(), key=lambda kv: (kv[1].get("input"), kv[1].get("enhancer")))] + [""]
    warned = sorted(((r.get("input"), r.get("enhancer"), r.get("detector")), k, w)
                    for k, r in results.items() for w in (r.get("warnings") or []))
    if warned:
        md += ["## Warnings of the runs (the elements' own; the numbers stand, read them with these)", ""]
        md += [f"- [{i} / {e} / {d}](runs/{k}.md): {w}" for (i, e, d), k, w in warned] + [""]
    if reused:
        names = sorted(f"{results[k]['input']}/{results[k]['enhancer']}/{results[k]['detector']}"
                       for k in reused if k in results)
        md += ["## Runs reused from an earlier invocation", "", ", ".join(names), ""]
    if chapter_part:
        md += ["## Findings of the chapter, on these runs", ""]
        md += [f"{n}. **{verdict}**: {text} — {ev}" for n, text, verdict, ev in chapter_part[1]]
        md += ["", f"Held: {sum(v == 'held' for _, _, v, _ in chapter_part[1])} of {len(chapter_part[1])} "
               "(issue 18's thresholds, pipelines/uwbench/chapter.py).", ""]
    for t in all_tables:
        md += [f"## {t.title}", ""]
        if t.note:
            md += [t.note, ""]
        md += _md_table(t) + ["", f"CSV: `{t.name}.csv`", ""]
    for name, title, _ in figures:
        md += [f"## {title}", "", f"![{title}]({name}.png)", ""]
    files.write_text(os.path.join(out, "report.md"), "\n".join(md))
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>uwbench: " + html.escape(exp.name) +
         "</title><style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
         "td,th{border:1px solid #999;padding:2px 6px;text-align:right}td:first-child{text-align:left}"
         "</style></head><body>", f"<h1>uwbench report: {html.escape(exp.name)}</h1>",
         f"<p>{len(results)} runs done, {len(failures)} failed, {len(reused)} reused.</p>"]
    if head:
        h.append("<h2>Provenance</h2><ul>" + "".join(f"<li>{html.escape(k)}: {html.escape(str(v))}</li>"
                                                      for k, v in head.items()) + "</ul>")
    if failures:
        h.append("<h2>Failed runs</h2><ul>" + "".join(
            f"<li><a href='runs/{html.escape(k)}.md'>{html.escape(str(f.get('input')))} / "
            f"{html.escape(str(f.get('enhancer')))} / {html.escape(str(f.get('detector')))}</a>: "
            f"{html.escape(str(f.get('error')))}</li>" for k, f in sorted(failures.items())) + "</ul>")
    if warned:
        h.append("<h2>Warnings of the runs</h2><ul>" + "".join(
            f"<li><a href='runs/{html.escape(k)}.md'>{html.escape(str(i))} / {html.escape(str(e))} / "
            f"{html.escape(str(d))}</a>: {html.escape(w)}</li>" for (i, e, d), k, w in warned) + "</ul>")
    if chapter_part:
        h.append("<h2>Findings of the chapter, on these runs</h2><ul>" + "".join(
            f"<li>{n}. <b>{html.escape(v)}</b>: {html.escape(t)} — {html.escape(ev)}</li>"
            for n, t, v, ev in chapter_part[1]) + "</ul>")
    for t in all_tables:
        h.append(f"<h2>{html.escape(t.title)}</h2>" + (f"<p>{html.escape(t.note)}</p>" if t.note else ""))
        body = []
        for n, row in enumerate(t.rows):
            cells = []
            for c, v in enumerate(row):
                key = t.links.get((n, c))
                text = html.escape(fmt(v))
                cells.append(f"<td><a href='runs/{key}.md'>{text}</a></td>" if key and text else f"<td>{text}</td>")
            body.append("<tr>" + "".join(cells) + "</tr>")
        h.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in t.header) + "</tr>" + "".join(body) +
                 "</table>")
    for name, title, png in figures:
        h.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(name)}' "
                 f"src='data:image/png;base64,{base64.b64encode(png).decode()}'>")
    h.append("</body></html>")
    files.write_text(os.path.join(out, "report.html"), "\n".join(h))
    return all_tables, figures, (chapter_part[1] if chapter_part else [])
