"""The experiment file: parsing, checking, and the list of runs it asks for."""
import os
import re
from fractions import Fraction
import shlex
import tomllib
from dataclasses import dataclass, field
from urllib.parse import parse_qsl

from synth import ENVS as SYNTH_ENVS  # pipelines/synth.py

TABLE_KINDS = ("table1", "table3", "table5", "figure3", "truth", "auto")


class ExperimentError(Exception):
    """A problem with the experiment file; the message names the file (and line)."""


@dataclass
class Input:
    name: str
    source: str              # as written
    launch: str              # gst-launch source part, ends in raw video
    truth: str | None = None  # truth JSONL beside a video file, when present
    synthetic: bool = False


@dataclass
class Grid:
    name: str
    inputs: list
    enhancers: list
    detectors: list
    tables: list


@dataclass
class Experiment:
    path: str
    name: str
    match_distance: float
    inputs: dict = field(default_factory=dict)     # name -> Input
    enhancers: dict = field(default_factory=dict)  # name -> preset text
    detectors: dict = field(default_factory=dict)  # name -> element text
    grids: list = field(default_factory=list)


# Frame rates of uwscenesrc's environment presets, as ./uwar synth writes them.
SYNTH_FPS = {env: spec[0] for env, spec in SYNTH_ENVS.items()}


def _fail(path, msg):
    raise ExperimentError(f"{path}: {msg}")


def enhancer_launch(preset):
    """'clahe clip-limit=2 ! wb' -> ['uwclahe clip-limit=2', 'uwwb']; 'none' -> []."""
    preset = preset.strip()
    if preset in ("", "none", "original"):
        return []
    parts = []
    for step in preset.split("!"):
        words = shlex.split(step)
        if not words:
            raise ValueError(f"empty step in enhancer preset '{preset}'")
        for w in words[1:]:
            if "=" not in w:
                raise ValueError(f"'{w}' in enhancer preset '{preset}' is not NAME=VALUE")
        parts.append(" ".join(["uw" + words[0]] + [shlex.quote(w) for w in words[1:]]))
    return parts


def _source(path, name, spec):
    base = os.path.dirname(os.path.abspath(path))
    truth = None
    if isinstance(spec, dict):
        if "source" not in spec:
            _fail(path, f"input '{name}' has no 'source'")
        truth = spec.get("truth")
        if truth is not None and not isinstance(truth, str):
            _fail(path, f"input '{name}': truth must be a file name, got {truth!r}")
        spec = spec["source"]
    if not isinstance(spec, str):
        _fail(path, f"input '{name}': source must be a string, got {spec!r}")
    if spec.startswith("synth:"):
        env, _, query = spec[len("synth:"):].partition("?")
        if not re.fullmatch(r"[A-Za-z0-9_-]+", env):
            _fail(path, f"input '{name}': bad synthetic environment '{env}' in '{spec}'")
        params = dict(parse_qsl(query, keep_blank_values=True))
        # As ./uwar synth --seconds: the environment's frame rate, and its whole camera path
        # (the approach from far to near) in the shortened clip, unless the query says otherwise.
        native = SYNTH_FPS.get(env, (30, 1))
        try:
            seconds = float(params.pop("seconds", "10"))
            rate = float(params["fps"]) if "fps" in params else native[0] / native[1]
        except ValueError:
            _fail(path, f"input '{name}': seconds and fps must be numbers in '{spec}'")
        if not (0 < seconds < 1e9 and 0 < rate <= 1000 and 1 <= seconds * rate < 2 ** 31):
            _fail(path, f"input '{name}': seconds and fps must be > 0 (fps at most 1000) and give 1 to "
                        f"2^31 frames in '{spec}'")
        fps = Fraction(params.pop("fps")).limit_denominator(1001) if "fps" in params else Fraction(*native)
        params.setdefault("path-duration", f"{seconds:g}")
        props = " ".join(f"{k}={shlex.quote(v)}" for k, v in params.items())
        launch = (f"uwscenesrc environment={env} num-buffers={max(1, round(seconds * fps))} {props} ! "
                  f"video/x-raw,framerate={fps.numerator}/{fps.denominator}")
        return Input(name, spec, launch, None, True)
    if spec.startswith("frames:"):
        pattern, _, query = spec[len("frames:"):].partition("?")
        params = dict(parse_qsl(query))
        pattern = os.path.join(base, pattern)
        fps = params.get("fps", "30")
        ext = os.path.splitext(pattern)[1].lower()
        mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}.get(ext)
        if not mime:
            _fail(path, f"input '{name}': frames must be .png or .jpg, got '{pattern}'")
        launch = (f"multifilesrc location={shlex.quote(pattern)} index=0 "
                  f"caps={shlex.quote(f'{mime},framerate={fps}/1')} ! decodebin")
        default_truth = os.path.join(os.path.dirname(pattern), "truth.jsonl")
    else:
        video = os.path.join(base, spec)
        launch = f"filesrc location={shlex.quote(video)} ! decodebin"
        default_truth = os.path.splitext(video)[0] + ".truth.jsonl"
    if truth is not None:
        truth = os.path.join(base, truth)
        if not os.path.isfile(truth):
            _fail(path, f"input '{name}': truth file '{truth}' does not exist")
    elif os.path.isfile(default_truth):
        truth = default_truth
    return Input(name, spec, launch, truth, False)


def _names(path, grid, key, known, what):
    names = grid.get(key, list(known))
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        _fail(path, f"grid '{grid.get('name')}': {key} must be a list of names")
    for n in names:
        if n not in known:
            _fail(path, f"grid '{grid.get('name')}': unknown {what} '{n}' (known: {', '.join(known)})")
    return names


def load(path):
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ExperimentError(f"{path}: no such experiment file")
    except UnicodeDecodeError as e:
        with open(path, "rb") as f:
            line = f.read()[:e.start].count(b"\n") + 1
        raise ExperimentError(f"{path}: line {line}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        # tomllib's message ends in "(at line N, column M)"; lead with the line.
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        where = f"line {m.group(1)}, column {m.group(2)}: " if m else ""
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        raise ExperimentError(f"{path}: {where}{msg}") from None
    known = {"experiment", "inputs", "enhancers", "detectors", "grid"}
    for k in data:
        if k not in known:
            _fail(path, f"unknown section '{k}' (known: {', '.join(sorted(known))})")
    meta = data.get("experiment", {})
    if not isinstance(meta, dict):
        _fail(path, "[experiment] must be a table")
    try:
        match_distance = float(meta.get("match_distance", 5.0))
    except (TypeError, ValueError):
        _fail(path, f"experiment.match_distance must be a number, got {meta.get('match_distance')!r}")
    if not 0 <= match_distance <= 10000:
        _fail(path, f"experiment.match_distance must be in 0..10000, got {match_distance}")
    exp = Experiment(path, str(meta.get("name", os.path.splitext(os.path.basename(path))[0])), match_distance)
    for section in ("inputs", "enhancers", "detectors"):
        if not data.get(section) or not isinstance(data[section], dict):
            _fail(path, f"section [{section}] is missing, empty or not a table")
    for name, spec in data["inputs"].items():
        exp.inputs[name] = _source(path, name, spec)
    for name, preset in data["enhancers"].items():
        if not isinstance(preset, str):
            _fail(path, f"enhancer '{name}' must be a string like \"clahe clip-limit=2\"")
        try:
            enhancer_launch(preset)
        except ValueError as e:
            _fail(path, f"enhancer '{name}': {e}")
        exp.enhancers[name] = preset
    for name, det in data["detectors"].items():
        if not isinstance(det, str) or not det.strip() or "!" in det:
            _fail(path, f"detector '{name}' must be one element with its properties, e.g. \"arucodetect\"")
        exp.detectors[name] = det.strip()
    grids = data.get("grid") or [{"name": "all"}]
    if not isinstance(grids, list) or not all(isinstance(g, dict) for g in grids):
        _fail(path, "grid must be an array of tables ([[grid]])")
    for i, g in enumerate(grids):
        gname = str(g.get("name", f"grid{i + 1}"))
        if not re.fullmatch(r"[A-Za-z0-9_-]+", gname):
            _fail(path, f"grid name '{gname}' may hold only letters, digits, '_' and '-'")
        g = dict(g, name=gname)
        tables = g.get("tables", list(TABLE_KINDS))
        if not isinstance(tables, list) or not all(isinstance(t, str) for t in tables):
            _fail(path, f"grid '{gname}': tables must be a list of names")
        for t in tables:
            if t not in TABLE_KINDS:
                _fail(path, f"grid '{gname}': unknown table '{t}' (known: {', '.join(TABLE_KINDS)})")
        exp.grids.append(Grid(gname, _names(path, g, "inputs", exp.inputs, "input"),
                              _names(path, g, "enhancers", exp.enhancers, "enhancer"),
                              _names(path, g, "detectors", exp.detectors, "detector"), tables))
    return exp


def run_key(inp, enh, det):
    return f"{inp}__{enh}__{det}"


def pipeline(exp, inp, enh, det):
    """The gst-launch description of one run, minus the sink's file locations.
    Enhancers are named enh0.., the detector det: their times are the pipeline's."""
    parts = [exp.inputs[inp].launch, "videoconvert"]
    for i, step in enumerate(enhancer_launch(exp.enhancers[enh])):
        words = step.split(" ", 1)
        parts += [" ".join([words[0], f"name=enh{i}"] + words[1:]), "videoconvert"]
    dwords = exp.detectors[det].split(" ", 1)
    parts.append(" ".join([dwords[0], "name=det"] + dwords[1:]))
    return " ! ".join(parts)


def runs(exp):
    """Every (input, enhancer, detector) the grids ask for, once, in grid order."""
    seen = {}
    for g in exp.grids:
        for i in g.inputs:
            for e in g.enhancers:
                for d in g.detectors:
                    key = run_key(i, e, d)
                    if key not in seen:
                        seen[key] = {"key": key, "input": i, "enhancer": e, "detector": d,
                                     "pipeline": pipeline(exp, i, e, d),
                                     "match_distance": exp.match_distance,
                                     "needs": sorted(_elements(exp, i, e, d))}
    return list(seen.values())


def _elements(exp, inp, enh, det):
    names = {"uwcountsink", exp.detectors[det].split()[0]}
    names.update(step.split()[0] for step in enhancer_launch(exp.enhancers[enh]))
    if exp.inputs[inp].synthetic:
        names.add("uwscenesrc")
    return names
