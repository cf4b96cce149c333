#!/usr/bin/python3
"""Bounded mutation fuzzing of uwbench's file parsers (libFuzzer cannot reach Python).

    /usr/bin/python3 tests/fuzz/fuzz_python.py experiment|truth SECONDS [--seed N]

Mutates the seed files of tests/fuzz/corpus/python_<parser>/ (bytes and lines: flips,
inserts, deletions, duplications, splices, interesting tokens such as nan, 1e999, [],
{}, invalid UTF-8) and feeds each result to the parser, then uses what it returns the
way uwbench does. The only allowed outcomes are a result, or the parser's own error
naming the file (ExperimentError; the truth reader's ValueError "FILE: line N: ..."),
with the line and column for TOML syntax errors. Anything else (another exception type,
a message without the file or line) is a finding: its input and traceback are written to
build-fuzz/findings/python-<parser>-<n>.{txt,trace}. Exit status 1 when there are findings.
"""
import argparse
import math
import os
import random
import re
import sys
import tempfile
import time
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "pipelines"))

from uwbench import experiment, match  # noqa: E402

TOKENS = [b"[", b"]", b"{", b"}", b'"', b"'", b"=", b",", b":", b"#", b"\n", b"\\", b"!", b"?",
          b"&", b"nan", b"inf", b"-inf", b"1e999", b"-1", b"0", b"1e-320", b"true", b"null",
          b"NaN", b"Infinity", b"[]", b"{}", b'""', b"[[grid]]", b"[inputs]", b"[experiment]",
          b"synth:", b"frames:", b"?seconds=", b"fps=nan", b"seconds=1e999", b'"frame"',
          b'"markers"', b'"corners"', b'"id"', b'"family"', b"\xff", b"\xc3(", b"\x00",
          b"9999999999999999999999", b"-0", b"1.5", b'"""', b"'''", b"\t", b"\r\n"]


# Values of every type for both formats (TOML and JSON spellings), to swap in for a value.
VALUES = [b"5", b"-3", b"0", b"1.5", b"nan", b"inf", b"NaN", b"Infinity", b"-Infinity", b"1e999",
          b"true", b"false", b"null", b'"x"', b'""', b'"synth:env1?seconds=nan"', b'"frames:a.bmp"',
          b"[]", b"[1]", b'["a"]', b"[[1, 2]]", b"[[1, 2], [3, 4], [5, 6], [7, 8]]", b"{}", b"{a = 1}",
          b'{"a": 1}', b'{ source = 5 }', b'{ source = "v.mp4", truth = 3 }', b"[1, 2, 3, 4, 5, 6, 7, 8]",
          b"9999999999999999999999", b"-0", b'"none"', b'"clahe ! "', b'"a b c"', b'"\\u0000"']
VALUE_RE = re.compile(rb'(=|:)[ \t]*("[^"\n]*"|\[[^\]\n]*\]|\{[^}\n]*\}|[^,\n}\]]+)')
KEYS = [b"experiment", b"inputs", b"enhancers", b"detectors", b"grid", b"name", b"tables",
        b"match_distance", b"source", b"truth", b"frame", b"markers", b"corners", b"id", b"family"]


def mutate(rng, data, seeds):
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(10)
        if op == 8:  # swap a value for one of another type
            vals = list(VALUE_RE.finditer(data))
            if vals:
                m = rng.choice(vals)
                data = data[:m.start(2)] + rng.choice(VALUES) + data[m.end(2):]
            continue
        if op == 9:  # a new "key = value" line (TOML) / "key": value member (JSON)
            lines = data.split(b"\n")
            k, v = rng.choice(KEYS), rng.choice(VALUES)
            lines.insert(rng.randrange(len(lines) + 1), k + b" = " + v if rng.random() < 0.5
                         else b'{"' + k + b'": ' + v + b'}')
            data = b"\n".join(lines)
            continue
        if op == 0 and data:  # flip a byte
            i = rng.randrange(len(data))
            data = data[:i] + bytes([rng.randrange(256)]) + data[i + 1:]
        elif op == 1:  # insert a token
            i = rng.randint(0, len(data))
            data = data[:i] + rng.choice(TOKENS) + data[i:]
        elif op == 2 and data:  # delete a range
            i = rng.randrange(len(data))
            data = data[:i] + data[i + rng.randint(1, 16):]
        elif op == 3:  # replace a number with an interesting one
            nums = list(re.finditer(rb"-?\d+(\.\d+)?", data))
            if nums:
                m = rng.choice(nums)
                data = data[:m.start()] + rng.choice(TOKENS[15:25] + [b"1.5", b"-0"]) + data[m.end():]
        else:  # line operations: duplicate, delete, swap, splice from another seed
            lines = data.split(b"\n")
            i = rng.randrange(len(lines))
            if op == 4:
                lines.insert(i, lines[i])
            elif op == 5 and len(lines) > 1:
                del lines[i]
            elif op == 6:
                j = rng.randrange(len(lines))
                lines[i], lines[j] = lines[j], lines[i]
            else:
                other = rng.choice(seeds).split(b"\n")
                lines.insert(i, rng.choice(other))
            data = b"\n".join(lines)
    return data[:1 << 16]


def run_experiment(path):
    """A result, or ExperimentError naming the file; the result must yield its runs."""
    try:
        exp = experiment.load(path)
    except experiment.ExperimentError as e:
        msg = str(e)
        if not msg.startswith(path + ": "):
            raise AssertionError(f"ExperimentError without the file name: {msg!r}")
        if "Invalid" in msg or "Expected" in msg or "Unclosed" in msg or "Illegal" in msg:
            if not re.search(r"line \d+, column \d+|at end of document", msg):  # TOML syntax
                raise AssertionError(f"TOML syntax error without its line: {msg!r}")
        return "error"
    for r in experiment.run_specs(exp, "fuzz"):
        assert isinstance(r.middle, str) and r.middle and len(r.key) == 64, r
        assert math.isfinite(r.match_distance)
    return "ok"


def run_truth(path):
    """A result, or ValueError 'FILE: line N: ...'; every frame must be matchable."""
    try:
        frames = match.load_truth(path)
    except ValueError as e:
        if type(e) is not ValueError or not re.match(re.escape(path) + r": line \d+: ", str(e)):
            raise
        return "error"
    for frame, markers in frames.items():
        assert isinstance(frame, int)
        m = match.match_frame(markers, markers, 5.0)  # the truth against itself: all found
        assert m["tp"] == len(markers), m
        assert m["fp"] + m["tp"] == len(markers)
    return "ok"


PARSERS = {"experiment": (run_experiment, ".toml"), "truth": (run_truth, ".jsonl")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("parser", choices=sorted(PARSERS))
    ap.add_argument("seconds", type=float)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--findings", default=os.path.join(ROOT, "build-fuzz", "findings"))
    a = ap.parse_args()
    run, suffix = PARSERS[a.parser]
    seed_dir = os.path.join(ROOT, "tests", "fuzz", "corpus", "python_" + a.parser)
    seeds = [open(os.path.join(seed_dir, n), "rb").read() for n in sorted(os.listdir(seed_dir))]
    os.makedirs(a.findings, exist_ok=True)
    rng = random.Random(a.seed)
    tmp = tempfile.mkdtemp(prefix="uwar-pyfuzz-")
    # What the experiment seed's truth = "truth.jsonl" refers to, beside the file.
    with open(os.path.join(tmp, "truth.jsonl"), "w") as f:
        f.write('{"frame": 0, "markers": []}\n')
    path = os.path.join(tmp, "input" + suffix)
    counts, seen, findings = {"ok": 0, "error": 0}, set(), 0
    end = time.monotonic() + a.seconds
    n = 0
    while time.monotonic() < end:
        data = seeds[n % len(seeds)] if n < len(seeds) else mutate(rng, rng.choice(seeds), seeds)
        n += 1
        with open(path, "wb") as f:
            f.write(data)
        try:
            counts[run(path)] += 1
        except Exception as e:  # noqa: BLE001 - that is the point
            tb = traceback.extract_tb(e.__traceback__)[-1]
            key = (type(e).__name__, tb.filename, tb.lineno)
            if key in seen:
                continue
            seen.add(key)
            findings += 1
            base = os.path.join(a.findings, f"python-{a.parser}-{findings}")
            with open(base + ".txt", "wb") as f:
                f.write(data)
            with open(base + ".trace", "w") as f:
                f.write(traceback.format_exc())
            print(f"finding {findings}: {type(e).__name__}: {e} at {tb.filename}:{tb.lineno} -> {base}.txt",
                  flush=True)
    print(f"{a.parser}: {n} executions in {a.seconds:g} s, {counts['ok']} parsed, {counts['error']} "
          f"rejected with the parser's own error, {findings} findings (distinct type and place)")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
