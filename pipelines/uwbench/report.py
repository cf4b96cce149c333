"""Tables and figures from the per-frame logs, in the chapter's forms, written as
report.md, a self-contained report.html and one CSV per table."""
import base64
import csv
import html
import io
import math
import os
import re

from uwbench.match import load_truth, match_frame

PIPELINE_ELEMENT = re.compile(r"^(enh\d+|det)$")  # the names experiment.pipeline gives
SIZE_BINS = [0, 8, 16, 24, 32, 48, 64, 96, 128, 192, 256, math.inf]


def label(enh, det):
    return f"{enh} + {det}"


def found_set(frame):
    return {(m["family"], m["id"]) for m in frame["markers"]}


def frame_ms(frame):
    return sum(v for k, v in frame.get("times_us", {}).items() if PIPELINE_ELEMENT.match(k)) / 1000.0


def attach_truth(exp, results):
    """Scores runs of inputs with a truth file the way uwcountsink scores synthetic ones."""
    cache = {}
    for key, r in results.items():
        inp = exp.inputs[r.get("input") or key.split("__")[0]]
        if not inp.truth or any("truth" in f for f in r["frames"]):
            continue
        if inp.truth not in cache:
            cache[inp.truth] = load_truth(inp.truth)
        truth = cache[inp.truth]
        for f in r["frames"]:
            f["truth"] = match_frame(truth.get(f["frame"], []), f["markers"], exp.match_distance)


def truth_totals(r):
    frames = [f for f in r["frames"] if "truth" in f]
    if not frames:
        return None
    tp = sum(f["truth"]["tp"] for f in frames)
    fp = sum(f["truth"]["fp"] for f in frames)
    misses = sum(f["truth"]["misses"] for f in frames)
    if all("squared_corner_error" in f["truth"] for f in frames):
        n = sum(f["truth"]["n_corners"] for f in frames)
        rmse = math.sqrt(sum(f["truth"]["squared_corner_error"] for f in frames) / n) if n else 0.0
    else:
        rmse = r["summary"].get("corner_rmse", 0.0)
    return {"frames": len(frames), "tp": tp, "fp": fp, "misses": misses,
            "recall": tp / (tp + misses) if tp + misses else 0.0,
            "precision": tp / (tp + fp) if tp + fp else 0.0, "corner_rmse": rmse}


class Table:
    def __init__(self, name, title, header, rows, note=""):
        self.name, self.title, self.header, self.rows, self.note = name, title, header, rows, note


def fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def build(exp, results):
    """(tables, figures) for every grid; figures are (name, title, png bytes)."""
    attach_truth(exp, results)
    tables, figures = [], []
    for g in exp.grids:
        pipes = [(e, d) for e in g.enhancers for d in g.detectors]
        run = lambda i, e, d: results.get(f"{i}__{e}__{d}")
        if "table1" in g.tables:
            sets = {}
            for p in pipes:
                for i in g.inputs:
                    r = run(i, *p)
                    for f in (r["frames"] if r else []):
                        sets.setdefault(p, {})[(i, f["frame"])] = found_set(f)
            header = ["pipeline", "found"] + [label(*p) for p in pipes]
            rows = []
            for a in pipes:
                sa = sets.get(a, {})
                row = [label(*a), sum(len(s) for s in sa.values())]
                for b in pipes:
                    sb = sets.get(b, {})
                    row.append(sum(len(s - sb.get(k, set())) for k, s in sa.items()))
                rows.append(row)
            tables.append(Table(f"table1_{g.name}", f"Table 1 ({g.name}): markers found, and found by the row "
                                "but not by the column (frame by frame, per marker id)", header, rows))
        if "table3" in g.tables:
            for d in g.detectors:
                rows = []
                totals = [0] * len(g.enhancers)
                for i in g.inputs:
                    row = [i]
                    for k, e in enumerate(g.enhancers):
                        r = run(i, e, d)
                        n = r["summary"]["markers_found"] if r else ""
                        totals[k] += n or 0
                        row.append(n)
                    rows.append(row)
                rows.append(["total"] + totals)
                tables.append(Table(f"table3_{g.name}_{d}", f"Tables 3/4 ({g.name}, {d}): markers found per "
                                    "input and enhancer", ["input"] + list(g.enhancers), rows))
        if "table5" in g.tables:
            rows = []
            for p in pipes:
                rs = [run(i, *p) for i in g.inputs if run(i, *p)]
                frames = sum(len(r["frames"]) for r in rs)
                markers = sum(len(f["markers"]) for r in rs for f in r["frames"])
                ms = sum(frame_ms(f) for r in rs for f in r["frames"])
                rows.append([label(*p), frames, markers, markers / frames if frames else 0.0,
                             ms / frames if frames else 0.0])
            tables.append(Table(f"table5_{g.name}", f"Table 5 ({g.name}): markers and milliseconds per frame",
                                ["pipeline", "frames", "markers", "markers_per_frame", "ms_per_frame"], rows,
                                "ms per frame: the enhancers' and the detector's own times (timing meta)."))
        if "figure3" in g.tables:
            for i in g.inputs:
                for d in g.detectors:
                    lines = {}
                    for e in g.enhancers:
                        r = run(i, e, d)
                        if r:
                            lines[e] = [len(f["markers"]) for f in r["frames"]]
                    if lines:
                        figures.append((f"figure3_{g.name}_{i}_{d}",
                                        f"Figure 3 ({g.name}): markers found per frame, {i}, {d}",
                                        plot_lines(lines, "frame", "markers found", f"{i}, {d}")))
        if "truth" in g.tables:
            rows = []
            bins = {}
            for i in g.inputs:
                for p in pipes:
                    r = run(i, *p)
                    t = truth_totals(r) if r else None
                    if not t:
                        continue
                    rows.append([i, label(*p), t["frames"], t["tp"], t["fp"], t["misses"], t["recall"],
                                 t["precision"], t["corner_rmse"]])
                    for f in r["frames"]:
                        for m in f.get("truth", {}).get("markers", []):
                            k = next(b for b in range(len(SIZE_BINS) - 1) if m["size_px"] < SIZE_BINS[b + 1])
                            cnt = bins.setdefault(label(*p), {}).setdefault(k, [0, 0])
                            cnt[0] += 1
                            cnt[1] += bool(m["found"])
            if rows:
                tables.append(Table(f"truth_{g.name}", f"Against truth ({g.name}): recall, precision and "
                                    "corner RMSE per input and pipeline",
                                    ["input", "pipeline", "frames", "tp", "fp", "misses", "recall", "precision",
                                     "corner_rmse_px"], rows,
                                    f"A detection matches a truth marker of the same family and id whose corners "
                                    f"are on average within {exp.match_distance:g} px."))
                srows, lines = [], {}
                for pl, bs in bins.items():
                    for k in sorted(bs):
                        n, found = bs[k]
                        hi = SIZE_BINS[k + 1]
                        srows.append([pl, f"{SIZE_BINS[k]}-{'' if math.isinf(hi) else hi}", n, found, found / n])
                    lines[pl] = ([SIZE_BINS[k] for k in sorted(bs)], [bs[k][1] / bs[k][0] for k in sorted(bs)])
                tables.append(Table(f"recall_size_{g.name}", f"Recall against marker size ({g.name})",
                                    ["pipeline", "size_px", "truth_markers", "found", "recall"], srows,
                                    "size: side of the square with the marker's image area."))
                figures.append((f"recall_size_{g.name}", f"Recall against marker size in pixels ({g.name})",
                                plot_xy(lines, "marker size (px, bin start)", "recall")))
        if "auto" in g.tables:
            tables.extend(auto_tables(exp, g, run))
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
                rows.append([i, d] + [t[e]["tp"] for e in fixed] + [best, t[best]["tp"], t[a]["tp"],
                             t[a]["tp"] / t[best]["tp"] if t[best]["tp"] else 0.0, t[a]["recall"],
                             t[a]["precision"], t[best]["precision"]])
    if not rows:
        return []
    return [Table(f"auto_{g.name}", f"uwauto against the fixed enhancers ({g.name}): true markers found",
                  ["input", "detector"] + fixed + ["best fixed", "best tp", "auto tp", "auto / best",
                                                   "auto recall", "auto precision", "best precision"], rows,
                  "best fixed: the fixed enhancer of the grid that found the most true markers for that input "
                  "and detector.")]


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


def write(exp, results, failures, out):
    tables, figures = build(exp, results)
    for t in tables:
        with open(os.path.join(out, t.name + ".csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(t.header)
            w.writerows(t.rows)
    for name, _, png in figures:
        with open(os.path.join(out, name + ".png"), "wb") as f:
            f.write(png)
    md = [f"# uwbench report: {exp.name}", "",
          f"Experiment `{exp.path}`: {len(results)} runs done, {len(failures)} failed.", ""]
    if failures:
        md += ["## Failed runs (retried on the next start)", ""]
        md += [f"- `{k}`: {f.get('error')}" for k, f in sorted(failures.items())] + [""]
    for t in tables:
        md += [f"## {t.title}", ""]
        if t.note:
            md += [t.note, ""]
        md += ["| " + " | ".join(t.header) + " |", "|" + "---|" * len(t.header)]
        md += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in t.rows] + ["", f"CSV: `{t.name}.csv`", ""]
    for name, title, _ in figures:
        md += [f"## {title}", "", f"![{title}]({name}.png)", ""]
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(md))
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>uwbench: " + html.escape(exp.name) +
         "</title><style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
         "td,th{border:1px solid #999;padding:2px 6px;text-align:right}td:first-child{text-align:left}"
         "</style></head><body>", f"<h1>uwbench report: {html.escape(exp.name)}</h1>",
         f"<p>{len(results)} runs done, {len(failures)} failed.</p>"]
    if failures:
        h.append("<h2>Failed runs</h2><ul>" + "".join(
            f"<li><code>{html.escape(k)}</code>: {html.escape(str(f.get('error')))}</li>"
            for k, f in sorted(failures.items())) + "</ul>")
    for t in tables:
        h.append(f"<h2>{html.escape(t.title)}</h2>" + (f"<p>{html.escape(t.note)}</p>" if t.note else ""))
        h.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in t.header) + "</tr>" + "".join(
            "<tr>" + "".join(f"<td>{html.escape(fmt(v))}</td>" for v in row) + "</tr>" for row in t.rows) +
            "</table>")
    for name, title, png in figures:
        h.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(name)}' "
                 f"src='data:image/png;base64,{base64.b64encode(png).decode()}'>")
    h.append("</body></html>")
    with open(os.path.join(out, "report.html"), "w") as f:
        f.write("\n".join(h))
    return tables, figures
