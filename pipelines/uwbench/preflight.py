"""Checks before any run starts, in the scorer's process with the built plugins: every
element and property of every preset exists (and is uwar's), every synthetic query key is a
uwscenesrc property whose value parses, every input file is there and readable (and how many
frames it has), every truth file is valid. Also the property values that key the runs."""
import os
import warnings

from uwbench.match import load_truth

_gst = None


class PreflightError(Exception):
    """A problem found before any run: the message names the input, preset or file."""


def gst():
    global _gst
    if _gst is None:
        import gi
        gi.require_version("Gst", "1.0")
        gi.require_version("GstPbutils", "1.0")
        from gi.repository import Gst
        Gst.init(None)
        _gst = Gst
    return _gst


def _value(v):
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if hasattr(v, "value_nick"):
        return v.value_nick
    if hasattr(v, "first_value_nick"):  # flags
        return int(v)
    to_string = getattr(v, "to_string", None)
    return to_string() if to_string else None


def element_properties(text, uwar_only=True):
    """Makes the element of gst-launch text 'uwclahe clip-limit=2'; returns every readable
    property's value after the settings (name -> value). Raises PreflightError naming an
    unknown element, an unknown property or a value that does not parse."""
    Gst = gst()
    try:
        # An out-of-range value makes GLib print a warning on stderr (it keeps the default);
        # it is caught as a Python warning here and reported below as the value's error.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            el = Gst.parse_launch(text)
    except Exception as e:  # GLib.Error: no element, no property, bad value
        raise PreflightError(f"'{text}': {getattr(e, 'message', e)}") from None
    factory = el.get_factory()
    if factory is None or factory.get_name() in ("pipeline", "bin"):
        raise PreflightError(f"'{text}': must be one element")
    plugin = factory.get_plugin_name() if factory else None
    if uwar_only and plugin != "uwar":
        raise PreflightError(f"'{text}': {factory.get_name() if factory else text} is not a uwar element")
    # Every value set in the text reads back (GLib leaves an out-of-range value at the default
    # with only a warning: the run would score the default under the preset's name).
    import shlex
    try:
        words = shlex.split(text)[1:]
    except ValueError:
        words = []
    names = [w.partition("=")[0] for w in words if "=" in w]
    twice = sorted({k for k in names if names.count(k) > 1})
    if twice:  # the last would win, and the first's read-back would be reported as invalid
        raise PreflightError(f"'{text}': {', '.join(twice)} set more than once")
    for word in words:
        k, eq, v = word.partition("=")
        spec = el.find_property(k) if eq else None
        if spec is None or v.startswith(("<", "{", "(")):  # arrays, lists, typed values ('(double)2')
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                got = el.get_property(k)
            except Exception:
                continue
        if not _reads_back(v, got):
            raise PreflightError(f"'{text}': {k}={v} is not a valid value for {factory.get_name()} "
                                 f"(it reads back as {_value(got)!r}{_range(spec)})")
    out = {}
    for p in el.list_properties():
        if p.name in ("name", "parent") or not (p.flags & 1):  # G_PARAM_READABLE
            continue
        try:
            with warnings.catch_warnings():  # a GLib critical of one element's getter is not ours to print
                warnings.simplefilter("ignore")
                out[p.name] = _value(el.get_property(p.name))
        except Exception:
            continue
    return out


def _reads_back(v, got):
    """Whether a property set from the text v reads back as got (a value GLib refused, out of
    range or not parsed, leaves the property as it was). Values of other types (flags, arrays,
    caps) are not compared."""
    if hasattr(got, "first_value_nick"):  # flags ('baiae+grid'): not compared
        return True
    if hasattr(got, "value_nick"):  # a GEnum: its nick, name or number
        return v.lower() in (str(got.value_nick).lower(), str(got.value_name).lower(), str(int(got)))
    if isinstance(got, bool):
        return v.lower() in (("true", "1", "yes") if got else ("false", "0", "no"))
    if isinstance(got, float):
        try:
            return abs(float(v) - got) <= 1e-6 * max(1.0, abs(got))
        except ValueError:
            return False
    if isinstance(got, int):
        try:
            return int(v, 0) == got
        except ValueError:
            return False
    if isinstance(got, str):
        return got == v or got.lower() == v.lower()
    return True


def _range(spec):
    lo, hi = getattr(spec, "minimum", None), getattr(spec, "maximum", None)
    return f", range {lo:g} to {hi:g}" if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) else ""


def check_synth_query(inp):
    """Every query key of a synthetic input is a uwscenesrc property and its value parses."""
    Gst = gst()
    src = inp.synth
    try:
        el = Gst.ElementFactory.make("uwscenesrc", None)
    except Exception:
        el = None
    if el is None:
        raise PreflightError(f"input '{inp.name}': uwscenesrc is not available")
    for k, _ in src.properties:
        if el.find_property(k) is None:
            raise PreflightError(f"input '{inp.name}': '{k}' is not a uwscenesrc property ('{inp.source}')")
    props = element_properties(src.element(), uwar_only=True)
    # A value that does not parse leaves the property at its default: say so.
    for k, v in src.properties:
        got = props.get(k)
        if not _reads_back(v, got):
            raise PreflightError(f"input '{inp.name}': {k}={v} is not a valid value for uwscenesrc "
                                 f"(it reads back as {got!r})")
    return props


def _frames_of_pattern(pattern):
    n = 0
    while os.path.isfile(pattern % n) if "%" in pattern else False:
        n += 1
    return n


def _frames_after_gap(pattern, n):
    """Files the pattern names with a number above n (the first missing one): multifilesrc
    stops at the gap, so they would be left out silently."""
    import re
    folder, name = os.path.split(pattern)
    m = re.search(r"%(0?)(\d*)d", name)
    if not m:
        return []
    rx = re.compile(re.escape(name[:m.start()]) + r"(\d+)" + re.escape(name[m.end():]) + "$")
    try:
        entries = os.listdir(folder or ".")
    except OSError:
        return []
    found = []
    for e in entries:
        k = rx.match(e)
        if k and int(k.group(1)) > n and pattern % int(k.group(1)) == os.path.join(folder, e):
            found.append(int(k.group(1)))
    return sorted(found)


def _readable(path, what):
    if not os.path.exists(path):
        raise PreflightError(f"{what}: '{path}' does not exist")
    if not os.path.isfile(path):
        raise PreflightError(f"{what}: '{path}' is not a regular file")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as e:
        raise PreflightError(f"{what}: '{path}' cannot be read ({e.strerror})") from None


def file_frames(path):
    """Frames of a video file from its container: the stream's frame count when the
    discoverer knows it, else duration x frame rate."""
    Gst = gst()
    from gi.repository import GstPbutils
    try:
        info = GstPbutils.Discoverer.new(30 * Gst.SECOND).discover_uri(Gst.filename_to_uri(path))
    except Exception as e:
        raise PreflightError(f"'{path}': not a video GStreamer can read ({getattr(e, 'message', e)})") from None
    videos = info.get_video_streams()
    if not videos:
        raise PreflightError(f"'{path}': has no video stream")
    v = videos[0]
    num, den = v.get_framerate_num(), v.get_framerate_denom()
    dur = info.get_duration()
    if not num or not den or dur in (0, Gst.CLOCK_TIME_NONE):
        return None
    return int(round(dur * num / (den * Gst.SECOND)))


def check_inputs(exp):
    """Files there and readable, frame counts, truth files valid; fills Input.identity and
    expected_frames. Returns the loaded truth by input name."""
    truths = {}
    for inp in exp.inputs.values():
        what = f"input '{inp.name}'"
        if inp.kind == "file":
            _readable(inp.path, what)
            st = os.stat(inp.path)
            inp.expected_frames = file_frames(inp.path)
            inp.identity = {"kind": "file", "path": os.path.abspath(inp.path), "size": st.st_size,
                            "mtime_ns": st.st_mtime_ns}
        elif inp.kind == "frames":
            n = _frames_of_pattern(inp.path)
            if n == 0:
                raise PreflightError(f"{what}: no frame '{inp.path % 0 if '%' in inp.path else inp.path}'")
            later = _frames_after_gap(inp.path, n)
            if later:
                raise PreflightError(f"{what}: frame {n} ('{inp.path % n}') is missing but {len(later)} "
                                     f"later frame(s) exist ('{inp.path % later[0]}'...): the sequence would "
                                     f"end at frame {n - 1}; number the frames without a gap")
            files = [inp.path % k for k in range(n)]
            for p in files:
                _readable(p, what)
            inp.expected_frames = n
            inp.identity = {"kind": "frames", "path": os.path.abspath(inp.path),
                            "files": [[os.path.getsize(p), os.stat(p).st_mtime_ns] for p in files]}
        if inp.truth:
            _readable(inp.truth, f"{what}: truth")
            try:
                truths[inp.name] = load_truth(inp.truth)
            except ValueError as e:
                raise PreflightError(str(e)) from None
            st = os.stat(inp.truth)
            inp.identity["truth"] = [os.path.abspath(inp.truth), st.st_size, st.st_mtime_ns]
    return truths


def missing_elements(names):
    Gst = gst()
    return [n for n in names if Gst.ElementFactory.find(n) is None]

