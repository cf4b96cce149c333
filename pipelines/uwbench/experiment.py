"""The experiment file: parsing, checking, and the list of runs it asks for."""
import dataclasses
import hashlib
import json
import os
import re
from fractions import Fraction
import shlex
import tomllib
from urllib.parse import parse_qsl

from uwbench.scenes import ENVS as SYNTH_ENVS
from uwbench.spec import Experiment, Grid, Input, RunSpec, SynthSource  # noqa: F401 (re-exported)

TABLE_KINDS = ("table1", "table3", "table5", "figure3", "truth", "auto", "ar")
NAME = re.compile(r"[A-Za-z0-9_-]+")
# Query keys of a synthetic input that are the scorer's, not uwscenesrc properties.
SCORER_KEYS = ("seconds", "fps", "encode")
# uwscenesrc properties the scorer sets itself.
RESERVED_PROPS = ("num-buffers", "truth-location", "name", "environment")
PROP_KEY = re.compile(r"[a-z][a-z0-9-]*")
PROP_VALUE = re.compile(r"[A-Za-z0-9_.,:+/-]*")


class ExperimentError(Exception):
    """A problem with the experiment file; the message names the file (and line)."""


# Frame rates of uwscenesrc's environment presets, as ./uwar synth writes them.
SYNTH_FPS = {env: spec[0] for env, spec in SYNTH_ENVS.items()}


def digest(obj):
    """sha256 of a JSON-able object (sorted keys): run and render keys."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def quote_props(props):
    return "".join(f" {k}={shlex.quote(str(v))}" for k, v in props)


def check_name(path, what, name):
    if not isinstance(name, str) or not NAME.fullmatch(name):
        _fail(path, f"{what} name {name!r} may hold only letters, digits, '_' and '-'")
    return name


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


def _synth(path, name, spec):
    env, _, query = spec[len("synth:"):].partition("?")
    if env not in SYNTH_ENVS:
        _fail(path, f"input '{name}': unknown synthetic environment '{env}' in '{spec}' "
                    f"(known: {', '.join(SYNTH_ENVS)})")
    params = {}
    try:
        fields = parse_qsl(query, keep_blank_values=True, strict_parsing=True) if query else []
    except ValueError:
        _fail(path, f"input '{name}': '{query}' in '{spec}' is not KEY=VALUE&KEY=VALUE")
    for k, v in fields:
        if not PROP_KEY.fullmatch(k):
            _fail(path, f"input '{name}': '{k}' in '{spec}' is not a uwscenesrc property name")
        if k in RESERVED_PROPS:
            _fail(path, f"input '{name}': '{k}' is set by the scorer, not in the query ('{spec}')")
        if not PROP_VALUE.fullmatch(v):
            _fail(path, f"input '{name}': the value of '{k}' in '{spec}' may hold only letters, digits "
                        f"and . , : + / _ -")
        if k in params:
            _fail(path, f"input '{name}': '{k}' given twice in '{spec}'")
        params[k] = v
    # As ./uwar synth --seconds: the environment's frame rate, and its whole camera path
    # (the approach from far to near) in the shortened clip, unless the query says otherwise.
    native, _, outputs = SYNTH_ENVS[env]
    try:
        seconds = float(params.pop("seconds", "10"))
        rate = float(params["fps"]) if "fps" in params else native[0] / native[1]
    except ValueError:
        _fail(path, f"input '{name}': seconds and fps must be numbers in '{spec}'")
    if not (0 < seconds < 1e9 and 0 < rate <= 1000 and 1 <= seconds * rate < 2 ** 31):
        _fail(path, f"input '{name}': seconds and fps must be > 0 (fps at most 1000) and give 1 to "
                    f"2^31 frames in '{spec}'")
    fps = Fraction(params.pop("fps")).limit_denominator(1001) if "fps" in params else Fraction(*native)
    path_duration = params.pop("path-duration", f"{seconds:g}")
    suffix, encode, width, height = outputs[0]   # the chapter's file type (env4: its MP4)
    # encode=none: no file; uwscenesrc's raw frames feed the runs with their truth in the
    # buffers (uwpose calibration=from-truth, uwcountsink's AR metrics: the ar table).
    live = params.pop("encode", "chapter")
    if live not in ("chapter", "none"):
        _fail(path, f"input '{name}': encode must be 'none' (uwscenesrc's frames, not rendered) or 'chapter' "
                    f"(the site's file type, the default), got '{live}' in '{spec}'")
    live = live == "none"
    src = SynthSource(env=env, frames=max(1, round(seconds * fps)), fps=(fps.numerator, fps.denominator),
                      path_duration=path_duration, properties=tuple(sorted(params.items())),
                      width=width, height=height, suffix="" if live else suffix, encode="" if live else encode,
                      live=live)
    return Input(name, spec, "synth", synth=src, expected_frames=src.frames)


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
        if truth is not None:
            _fail(path, f"input '{name}': a synthetic input has its own truth")
        return _synth(path, name, spec)
    if spec.startswith("frames:"):
        pattern, _, query = spec[len("frames:"):].partition("?")
        params = dict(parse_qsl(query))
        unknown = set(params) - {"fps"}
        if unknown:
            _fail(path, f"input '{name}': unknown key {', '.join(sorted(unknown))} in '{spec}' (known: fps)")
        pattern = os.path.join(base, pattern)
        fps = params.get("fps", "30")
        if not re.fullmatch(r"[0-9]{1,4}", fps) or int(fps) < 1:
            _fail(path, f"input '{name}': fps must be a whole number 1..9999 in '{spec}'")
        ext = os.path.splitext(pattern)[1].lower()
        mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}.get(ext)
        if not mime:
            _fail(path, f"input '{name}': frames must be .png or .jpg, got '{pattern}'")
        launch = (f"multifilesrc location={shlex.quote(pattern)} index=0 "
                  f"caps={shlex.quote(f'{mime},framerate={fps}/1')} ! decodebin")
        default_truth = os.path.join(os.path.dirname(pattern), "truth.jsonl")
        kind, where = "frames", pattern
    else:
        video = os.path.join(base, spec)
        launch = f"filesrc location={shlex.quote(video)} ! decodebin"
        default_truth = os.path.splitext(video)[0] + ".truth.jsonl"
        kind, where = "file", video
    if truth is not None:
        truth = os.path.join(base, truth)
        if not os.path.isfile(truth):
            _fail(path, f"input '{name}': truth file '{truth}' does not exist")
    elif os.path.isfile(default_truth):
        truth = default_truth
    return Input(name, spec, kind, launch=launch, path=where, truth=truth)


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
    unknown = set(meta) - {"name", "match_distance", "chapter"}
    if unknown:
        _fail(path, f"unknown key {', '.join(sorted(unknown))} in [experiment] (known: name, match_distance, chapter)")
    ename = meta.get("name", os.path.splitext(os.path.basename(path))[0])
    check_name(path, "experiment", ename)
    chapter = meta.get("chapter", False)
    if not isinstance(chapter, bool):
        _fail(path, f"experiment.chapter must be true or false, got {chapter!r}")
    with open(path, "rb") as f:
        file_digest = hashlib.sha256(f.read()).hexdigest()
    exp = Experiment(path, ename, match_distance, chapter=chapter, digest=file_digest)
    for section in ("inputs", "enhancers", "detectors"):
        if not data.get(section) or not isinstance(data[section], dict):
            _fail(path, f"section [{section}] is missing, empty or not a table")
    for name, spec in data["inputs"].items():
        exp.inputs[check_name(path, "input", name)] = _source(path, name, spec)
    for name, preset in data["enhancers"].items():
        check_name(path, "enhancer", name)
        if not isinstance(preset, str):
            _fail(path, f"enhancer '{name}' must be a string like \"clahe clip-limit=2\"")
        try:
            enhancer_launch(preset)
        except ValueError as e:
            _fail(path, f"enhancer '{name}': {e}")
        exp.enhancers[name] = preset
    for name, det in data["detectors"].items():
        check_name(path, "detector", name)
        if not isinstance(det, str) or not det.strip() or not all(_words_ok(step) for step in det.split("!")):
            _fail(path, f"detector '{name}' must be one element with its properties, e.g. \"arucodetect\", "
                        f"optionally followed by elements after it, e.g. \"uwaruco ! uwtrack board=sheet\"")
        exp.detectors[name] = " ! ".join(step.strip() for step in det.split("!"))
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


def _words_ok(text):
    try:
        words = shlex.split(text)
    except ValueError:
        return False
    return bool(words) and all("=" in w for w in words[1:])


# Enhancers whose output depends on the detector behind them: they steer by the detector's
# upstream "uw-marker-quads" event (docs/metadata.md), so one such chain can feed one detector
# only. tests/python/test_score_groups.py checks this list against the plugins' sources.
FEEDBACK_ELEMENTS = ("uwmbwb", "uwauto")


def chain_and_detector(exp, enh, det):
    """A run's pipeline after its source in two parts: the chain (videoconvert, the enhancers
    named enh0.., videoconverts) and the detector named det: their times are the pipeline's."""
    parts = ["videoconvert"]
    for i, step in enumerate(enhancer_launch(exp.enhancers[enh])):
        words = step.split(" ", 1)
        parts += [" ".join([words[0], f"name=enh{i}"] + words[1:]), "videoconvert"]
    return " ! ".join(parts), " ! ".join(_detector_steps(exp, det, named=True))


def _detector_steps(exp, det, named=False):
    """The detector preset's elements as gst-launch text: the detector (named det when
    named), then the elements after it (uwtrack, uwpose, ...)."""
    steps = []
    for n, step in enumerate(exp.detectors[det].split("!")):
        words = shlex.split(step)
        head = [words[0], "name=det"] if named and n == 0 else [words[0]]
        steps.append(" ".join(head + [shlex.quote(w) for w in words[1:]]))
    return steps


def pipeline(exp, enh, det):
    """The gst-launch description of a run after its source, minus the sink."""
    return " ! ".join(chain_and_detector(exp, enh, det))


def chain_is_shareable(exp, enh):
    """True when the enhancer chain's frames do not depend on the detector behind it (no
    FEEDBACK_ELEMENTS in it): one chain may then feed several detectors through a tee."""
    return not any(step.split()[0] in FEEDBACK_ELEMENTS for step in enhancer_launch(exp.enhancers[enh]))


def element_steps(exp, enh, det):
    """The gst-launch text of each element of a run after its source (for the preflight)."""
    return enhancer_launch(exp.enhancers[enh]) + _detector_steps(exp, det)


def combinations(exp):
    """Every (input, enhancer, detector) the grids ask for, once, in grid order."""
    seen = {}
    for g in exp.grids:
        for i in g.inputs:
            for e in g.enhancers:
                for d in g.detectors:
                    seen.setdefault((i, e, d), None)
    return list(seen)


def needs(exp, inp, enh, det):
    names = {"uwcountsink"} | {step.split()[0] for step in _detector_steps(exp, det)}
    names.update(step.split()[0] for step in enhancer_launch(exp.enhancers[enh]))
    if exp.inputs[inp].synthetic:
        names.add("uwscenesrc")
    return tuple(sorted(names))


def run_specs(exp, build, element_props=None, timing=False, **common):
    """RunSpecs of every combination, keyed by the digest of what determines the result:
    the launch line, every property of every element (element_props: step text -> dict),
    the input's identity and the build (build: its digest). common: RunSpec fields."""
    element_props = element_props or {}
    out = []
    for i, e, d in combinations(exp):
        inp = exp.inputs[i]
        chain, detect = chain_and_detector(exp, e, d)
        middle = f"{chain} ! {detect}"
        described = {"kind": inp.kind, "path": inp.path, "launch": inp.launch,
                     "synth": dataclasses.asdict(inp.synth) if inp.synth else None, "identity": inp.identity}
        key = digest({"input": described, "middle": middle, "match_distance": exp.match_distance,
                      "elements": [element_props.get(st) for st in element_steps(exp, e, d)],
                      "build": build, "timing": timing, "env": common.get("env") or {}})
        out.append(RunSpec(key=key, input=i, enhancer=e, detector=d, middle=middle, chain=chain, detect=detect,
                           shares_chain=chain_is_shareable(exp, e),
                           match_distance=exp.match_distance, needs=needs(exp, i, e, d),
                           source_launch=inp.synth.launch() if inp.synth and inp.synth.live else inp.launch,
                           synth=None if inp.synth and inp.synth.live else inp.synth,
                           expected_frames=inp.expected_frames,
                           frame_tolerance=1 if inp.kind == "file" else 0, timing=timing, **common))
    return out
