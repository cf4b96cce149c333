"""The public contract of every element the uwar plugin registers, as a gst-launch or Python
user touches it: gst-inspect without criticals, the property tables of docs/*.md equal to the
GParamSpecs, values round-trip, out-of-range values are refused, nicks parse, default names,
settings refused at start in GStreamer's error domains (docs/errors.md).

Generic: it walks whatever the plugin registers, so a new element or property without its
docs row fails here with a message saying what is missing."""
import math
import os
import re
import subprocess
import sys
import threading
import time

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
sys.path.insert(0, os.path.dirname(__file__))

import gi  # noqa: E402

gi.require_version("Gst", "1.0")
from gi.repository import GLib, GObject, Gst  # noqa: E402

import proptable as pt  # noqa: E402

Gst.init(None)
# GLib warns of every refused out-of-range value: that is the behaviour under test.
pytestmark = pytest.mark.filterwarnings("ignore::Warning")


def elements():
    plugin = Gst.Registry.get().find_plugin("uwar")
    assert plugin is not None, "the uwar plugin is not on GST_PLUGIN_PATH (run through ./uwar test)"
    return sorted(f.get_name() for f in Gst.Registry.get().get_feature_list_by_plugin("uwar")
                  if isinstance(f, Gst.ElementFactory))


ELEMENTS = elements()
NUMERIC = set(pt._INT_TYPES) | set(pt._FLOAT_TYPES)


def page(name):
    path = os.path.join(ROOT, "docs", name + ".md")
    assert os.path.exists(path), f"element {name} has no docs page docs/{name}.md (see docs/errors.md, 'Property tables')"
    return open(path, encoding="utf-8").read()


def close(a, b):
    return a == b or (isinstance(a, float) and math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12))


def parse_number(text, kind):
    text = text.strip().replace("−", "-")
    if text == "max":
        return sys.float_info.max
    if text == "-max":
        return -sys.float_info.max
    return int(text) if kind in pt._INT_TYPES.values() else float(text)


def test_the_plugin_registers_every_known_element():
    # A floor, not the list: other elements may be added (uwtrack, uwauto, ...).
    assert len(ELEMENTS) >= 18, ELEMENTS


@pytest.mark.parametrize("name", ELEMENTS)
def test_gst_inspect_of_the_element_prints_no_critical(name):
    r = subprocess.run(["gst-inspect-1.0", name], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, G_DEBUG="fatal-criticals"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "CRITICAL" not in r.stderr, r.stderr[-2000:]


def test_gst_inspect_of_everything_prints_no_critical():
    r = subprocess.run(["gst-inspect-1.0", "-a"], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, G_DEBUG="fatal-criticals"))
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize("name", ELEMENTS)
def test_the_default_instance_name_is_the_factory_name_and_a_number(name):
    e = Gst.ElementFactory.make(name)
    assert re.fullmatch(re.escape(name) + r"\d+", e.get_name()), e.get_name()


@pytest.mark.parametrize("name", ELEMENTS)
def test_the_docs_property_table_equals_the_element_properties(name):
    try:
        rows = pt.parse_page(page(name))
    except ValueError as err:
        pytest.fail(f"docs/{name}.md: {err} (format: docs/errors.md, 'Property tables')")
    e = Gst.ElementFactory.make(name)
    props = {p.name: p for p in pt.own_properties(e)}
    missing = sorted(set(props) - set(rows))
    extra = sorted(set(rows) - set(props))
    assert not missing, f"docs/{name}.md lacks rows for {missing}"
    assert not extra, f"docs/{name}.md documents properties {name} does not have: {extra}"
    problems = []
    for pname, p in props.items():
        type_cell, default_cell, meaning = rows[pname]
        assert meaning.strip(), f"docs/{name}.md: {pname} has no meaning"
        want_type = pt.type_cell(p)
        # numbers compared as numbers: "0 – 1e6" and "0.0 – 1e+06" are the same range
        got_base, _, got_flags = type_cell.partition("; ")
        want_base, _, want_flags = want_type.partition("; ")
        if got_flags != want_flags:
            problems.append(f"{pname}: flags '{got_flags}', the element's are '{want_flags}'")
        if p.value_type in NUMERIC:
            kind, _, rng = got_base.partition(", ")
            lo, _, hi = rng.partition(pt.DASH.strip())
            want_kind = want_base.split(",")[0]
            try:
                ok = kind == want_kind and close(parse_number(lo, kind), p.minimum) and \
                    close(parse_number(hi, kind), p.maximum)
            except ValueError:
                ok = False
            if not ok:
                problems.append(f"{pname}: '{got_base}', the element has '{want_base}'")
            try:
                if not close(parse_number(default_cell, kind), p.default_value):
                    problems.append(f"{pname}: default {default_cell}, the element's is {p.default_value}")
            except ValueError:
                problems.append(f"{pname}: default '{default_cell}' is not a number")
        else:
            if got_base != want_base:
                problems.append(f"{pname}: '{got_base}', the element has '{want_base}'")
            want_default = pt.default_cell(e, p)
            if default_cell != want_default.strip("`"):
                problems.append(f"{pname}: default '{default_cell}', the element's is '{want_default}'")
    assert not problems, f"docs/{name}.md disagrees with {name}:\n  " + "\n  ".join(problems)


def writable(e):
    return [p for p in pt.own_properties(e) if p.flags & GObject.ParamFlags.WRITABLE]


@pytest.mark.parametrize("name", ELEMENTS)
def test_every_writable_property_round_trips_its_default_min_and_max(name):
    e = Gst.ElementFactory.make(name)
    for p in writable(e):
        if p.value_type in NUMERIC:
            values = [p.default_value, p.minimum, p.maximum]
        elif p.value_type == GObject.TYPE_BOOLEAN:
            values = [True, False, p.default_value]
        elif p.value_type == GObject.TYPE_STRING:
            values = ["x", p.default_value or ""]
        else:
            continue  # enums, flags, arrays: by their text below
        for v in values:
            e.set_property(p.name, v)
            got = e.get_property(p.name)
            assert close(got, v), f"{name} {p.name}: set {v!r}, got {got!r}"


def ready_only(p):
    """Writable, and changeable only in NULL or READY (gst-inspect's words)."""
    return bool(p.flags & GObject.ParamFlags.WRITABLE and p.flags & Gst.PARAM_MUTABLE_READY and
                not p.flags & (Gst.PARAM_MUTABLE_PAUSED | Gst.PARAM_MUTABLE_PLAYING))


def another_value(p, value):
    """A valid value of @p other than @value, or None."""
    t = p.value_type
    if t in NUMERIC:
        return p.maximum if not close(value, p.maximum) else p.minimum
    if t == GObject.TYPE_BOOLEAN:
        return not value
    if t == GObject.TYPE_STRING:
        return (value or "") + "x"
    if GObject.type_is_a(t, GObject.TYPE_ENUM) or GObject.type_is_a(t, GObject.TYPE_FLAGS):
        others = [v for k, v in sorted(pt.enum_values(p).items()) if k != int(value)]
        return others[-1] if others else None
    return None  # arrays: by gst-launch text elsewhere


READY_ONLY = [n for n in ELEMENTS if any(ready_only(p) for p in pt.own_properties(Gst.ElementFactory.make(n)))]
ALONE = {"uwpose": {"approximate-fov": 60.0}}  # what an element needs to start on its own


@pytest.mark.parametrize("name", READY_ONLY)
def test_a_property_changeable_only_in_ready_keeps_its_value_while_running_and_changes_after_stop(name):
    # gst-inspect promises "changeable only in NULL or READY state": a value set while the
    # element runs is refused (with a warning), so the value read back is the one in use.
    e = Gst.ElementFactory.make(name)
    for k, v in ALONE.get(name, {}).items():
        e.set_property(k, v)
    props = [p for p in pt.own_properties(e) if ready_only(p) and another_value(p, e.get_property(p.name)) is not None]
    assert e.set_state(Gst.State.PAUSED) != Gst.StateChangeReturn.FAILURE, f"{name} does not start alone"
    try:
        for p in props:
            before = e.get_property(p.name)
            e.set_property(p.name, another_value(p, before))
            after = e.get_property(p.name)
            assert pt.value_text(p, after) == pt.value_text(p, before), \
                f"{name} {p.name}: set while running, reads {pt.value_text(p, after)} (was {pt.value_text(p, before)})"
    finally:
        e.set_state(Gst.State.NULL)
    for p in props:
        want = another_value(p, e.get_property(p.name))
        e.set_property(p.name, want)
        assert pt.value_text(p, e.get_property(p.name)) == pt.value_text(p, want), f"{name} {p.name} after stop"


@pytest.mark.parametrize("name", ELEMENTS)
def test_every_enum_and_flag_nick_is_taken_by_the_launch_syntax_and_read_back(name):
    e = Gst.ElementFactory.make(name)
    for p in writable(e):
        if not (GObject.type_is_a(p.value_type, GObject.TYPE_ENUM) or
                GObject.type_is_a(p.value_type, GObject.TYPE_FLAGS)):
            continue
        for nick in pt.enum_nicks(p):
            # gst_parse_launch is gst-launch's parser; FATAL_ERRORS makes a refused value an error
            pipe = Gst.parse_launch_full(f"{name} {p.name}={nick}", None, Gst.ParseFlags.FATAL_ERRORS)
            el = pipe if isinstance(pipe, Gst.Element) and pipe.get_factory() else pipe.get_children()[0]
            assert pt.value_text(p, el.get_property(p.name)) == nick, f"{name} {p.name}={nick}"


@pytest.mark.parametrize("name", [n for n in ELEMENTS if any(
    GObject.type_is_a(p.value_type, GObject.TYPE_ENUM) for p in pt.own_properties(Gst.ElementFactory.make(n)))])
def test_gst_launch_takes_an_enum_nick(name):
    e = Gst.ElementFactory.make(name)
    p = next(p for p in writable(e) if GObject.type_is_a(p.value_type, GObject.TYPE_ENUM))
    nick = pt.enum_nicks(p)[-1]
    # parse only: the pipeline goes to NULL at once (--dry-run does not exist in 1.22)
    r = subprocess.run(["gst-launch-1.0", "-q", "fakesrc", "num-buffers=0", "!", name, f"{p.name}={nick}",
                        "!", "fakesink"], capture_output=True, text=True, timeout=60)
    assert "could not set property" not in (r.stdout + r.stderr), r.stdout + r.stderr


@pytest.mark.parametrize("name", ELEMENTS)
def test_out_of_range_values_are_refused(name):
    e = Gst.ElementFactory.make(name)
    for p in writable(e):
        if p.value_type not in NUMERIC:
            continue
        before = e.get_property(p.name)
        for bad, bound in ((p.minimum, "min"), (p.maximum, "max")):
            if p.value_type in pt._FLOAT_TYPES:
                if abs(bad) >= sys.float_info.max / 2:
                    continue
                bad = bad - max(1.0, abs(bad)) if bound == "min" else bad + max(1.0, abs(bad))
            else:
                limits = {GObject.TYPE_INT: (-2**31, 2**31 - 1), GObject.TYPE_UINT: (0, 2**32 - 1),
                          GObject.TYPE_INT64: (-2**63, 2**63 - 1), GObject.TYPE_UINT64: (0, 2**64 - 1)}
                lo, hi = limits.get(p.value_type, (bad, bad))
                bad = bad - 1 if bound == "min" else bad + 1
                if not lo <= bad <= hi:
                    continue
            pipe = None
            try:
                pipe = Gst.parse_launch_full(f"{name} {p.name}={bad}", None, Gst.ParseFlags.FATAL_ERRORS)
            except GLib.Error:
                continue  # refused by the parser: what we want
            el = pipe if pipe.get_factory() else pipe.get_children()[0]
            assert close(el.get_property(p.name), before), \
                f"{name} {p.name}={bad} (outside {p.minimum}..{p.maximum}) was stored"


# -- Settings are refused at start (READY -> PAUSED), in GStreamer's domains -------------------

def start(description):
    """set_state(PAUSED)'s return and the first error (domain, code, text) posted."""
    pipe = Gst.parse_launch(description)
    ret = pipe.set_state(Gst.State.PAUSED)
    if ret == Gst.StateChangeReturn.ASYNC:
        ret = pipe.get_state(10 * Gst.SECOND)[0]
    msg = pipe.get_bus().pop_filtered(Gst.MessageType.ERROR)
    pipe.set_state(Gst.State.NULL)
    if msg is None:
        return ret, None
    err, debug = msg.parse_error()
    return ret, (err.domain, err.code, err.message, msg.src.get_name())


RES = GLib.quark_to_string(Gst.ResourceError.quark()) if hasattr(Gst.ResourceError, "quark") else "gst-resource-error-quark"

SETTINGS_AT_START = [
    ("arucodetect dictionary=tag36h11", "SETTINGS", "tag36h11"),
    ("arucodetect adaptive-thresh-win-size-min=33 adaptive-thresh-win-size-max=23", "SETTINGS", "adaptive-thresh-win-size-min"),
    ("uwaruco window-small=1", "SETTINGS", "window-small=1 is no threshold window"),
    ("uwaruco window-large=2", "SETTINGS", "window-large=2 is no threshold window"),
    ("uwaruco window-small=0 window-medium=0 window-large=0", "SETTINGS", "every threshold window is 0"),
    ("uwmedian window=4", "SETTINGS", "window (4) must be odd"),
    ("uwwb black-percentile=99 white-percentile=1", "SETTINGS", "black-percentile (99)"),
    ("uwmbwb black-percentile=99 white-percentile=1", "SETTINGS", "black-percentile (99)"),
    ("uwpose", "SETTINGS", "no camera calibration"),
    ("uwpose approximate-fov=60 board=file", "SETTINGS", "board-file"),
    ("uwpose approximate-fov=60 distortion=\"<0.1, 0.0, 0.0, 0.0, 0.0, 0.1>\"", "SETTINGS", "at most 5"),
    ("uwoverlay model-offset=\"<1.0, 2.0>\"", "SETTINGS", "model-offset"),
    ("uwpose approximate-fov=60 board=grid board-dictionary=DICT_6x6_50", "SETTINGS",
     "board-dictionary: unknown dictionary 'DICT_6x6_50' (known: DICT_4X4_50"),
    ("uwpose approximate-fov=60 board-dictionary=FOO", "SETTINGS", "board-dictionary: unknown dictionary 'FOO'"),
    ("arucodetect dictionary-file=/nonexistent/dict.yml", "NOT_FOUND", "/nonexistent/dict.yml"),
    ("aruco3detect params-file=/nonexistent/p.yml", "NOT_FOUND", "/nonexistent/p.yml"),
    ("uwpose calibration=/nonexistent/cam.yml", "NOT_FOUND", "/nonexistent/cam.yml"),
    ("uwpose approximate-fov=60 board=file board-file=/nonexistent/b.yml", "NOT_FOUND", "/nonexistent/b.yml"),
    ("uwoverlay model-location=/nonexistent/villa.obj", "NOT_FOUND", "/nonexistent/villa.obj"),
    ("uwpose calibration=/", "OPEN_READ", "is a directory"),
    ("uwpose calibration=/dev/zero", "OPEN_READ", "is not a regular file"),
    ("arucodetect dictionary-file=/dev/zero", "OPEN_READ", "is not a regular file"),
    ("uwtrack board=file board-file=/nonexistent/b.yml", "NOT_FOUND", "board-file '/nonexistent/b.yml': no such file"),
    ("uwtrack board=file board-file=/", "OPEN_READ", "is a directory"),
    ("uwaruco board=file board-file=/nonexistent/b.yml", "NOT_FOUND", "board-file '/nonexistent/b.yml': no such file"),
    ("uwtrack board=foo", "SETTINGS", "board 'foo'"),
    ("uwtrack board=file", "SETTINGS", "board-file"),
    ("uwtrack acquire=DICT_6X6_50", "SETTINGS", "needs a board"),
    ("uwtrack board=baiae acquire=DICT_6x6_50", "SETTINGS", "unknown dictionary 'DICT_6x6_50'"),
    ("uwauto arms=foo", "SETTINGS", "foo"),
    ("uwauto arms=clahe2,stretch initial=deblur4", "SETTINGS", "initial 'deblur4'"),
    ("apriltagdetect dictionary-file=/", "OPEN_READ", "is a directory"),
]


@pytest.mark.parametrize("element,code,text", SETTINGS_AT_START)
def test_impossible_settings_fail_the_state_change_to_paused_with_the_error(element, code, text):
    ret, err = start(f"videotestsrc num-buffers=1 ! video/x-raw,width=64,height=48 ! {element} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE, (ret, err)
    assert err is not None, "no error posted"
    domain, c, message, src = err
    assert domain == "gst-resource-error-quark", err
    assert c == int(getattr(Gst.ResourceError, code)), err
    assert text in message, err
    assert src == element.split()[0] + "0" or src.startswith(element.split()[0]), err


def test_an_unreadable_file_is_open_read(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root reads every file")
    f = tmp_path / "cam.yml"
    f.write_text("x: 1\n")
    f.chmod(0)
    ret, err = start(f"videotestsrc num-buffers=1 ! uwpose calibration={f} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE and err[1] == int(Gst.ResourceError.OPEN_READ), err


BOARD_FILE = """%YAML:1.0
dictionary: {family}
markers:
  - {{ id: 0, corners: [[-0.1, 0.05, 0], [0.0, 0.05, 0], [0.0, -0.05, 0], [-0.1, -0.05, 0]] }}
"""


def test_a_board_file_naming_an_unknown_dictionary_stops_uwpose_at_start_naming_file_line_and_known_names(tmp_path):
    f = tmp_path / "board.yml"
    f.write_text(BOARD_FILE.format(family="FOO"))
    ret, err = start(f"videotestsrc num-buffers=1 ! uwpose approximate-fov=60 board=file board-file={f} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE, (ret, err)
    assert err[1] == int(Gst.ResourceError.SETTINGS), err
    assert str(f) in err[2] and "line 2" in err[2] and "unknown dictionary 'FOO'" in err[2] and "DICT_6X6_50" in err[2], err


@pytest.mark.parametrize("family", ["DICT_6X6_50", "tag36h11", "custom.yml", ""])
def test_a_board_dictionary_that_markers_can_be_reported_under_starts(tmp_path, family):
    f = tmp_path / "board.yml"
    f.write_text(BOARD_FILE.format(family=family) if family else BOARD_FILE.replace("dictionary: {family}\n", "").format())
    named = family or '""'
    ret, err = start(f"videotestsrc num-buffers=1 ! uwpose approximate-fov=60 board=grid+file board-file={f} "
                     f"board-dictionary={named} ! fakesink")
    assert ret != Gst.StateChangeReturn.FAILURE and err is None, err


@pytest.mark.parametrize("element", ["uwpose calibration={f}", "uwpose approximate-fov=60 board=file board-file={f}",
                                     "uwtrack board=file board-file={f}", "arucodetect dictionary-file={f}"])
def test_a_fifo_named_as_a_settings_file_is_open_read_without_blocking(tmp_path, element):
    f = tmp_path / "fifo"
    os.mkfifo(f)
    ret, err = start(f"videotestsrc num-buffers=1 ! {element.format(f=f)} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE and err is not None, (ret, err)
    assert err[0] == "gst-resource-error-quark" and err[1] == int(Gst.ResourceError.OPEN_READ), err
    assert str(f) in err[2] and "not a regular file" in err[2], err


@pytest.mark.parametrize("props", ["backdrop-location=/dev/zero", "path=file trajectory-location=/dev/zero"])
def test_uwscenesrc_refuses_a_device_as_its_input_file_with_open_read(props):
    ret, err = start(f"uwscenesrc num-buffers=1 {props} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE and err is not None, (ret, err)
    assert err[0] == "gst-resource-error-quark" and err[1] == int(Gst.ResourceError.OPEN_READ), err


def test_a_malformed_board_file_stops_uwtrack_with_settings_naming_file_and_line(tmp_path):
    f = tmp_path / "board.yml"
    f.write_text("%YAML:1.0\nmarkers: [1, 2\n")
    ret, err = start(f"videotestsrc num-buffers=1 ! uwtrack board=file board-file={f} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE, (ret, err)
    assert err[0] == "gst-resource-error-quark" and err[1] == int(Gst.ResourceError.SETTINGS), err
    assert str(f) in err[2] and "line 2" in err[2], err


def test_uwposes_approximate_fov_warning_is_a_resource_settings_warning():
    pipe = Gst.parse_launch("videotestsrc num-buffers=1 ! uwpose approximate-fov=60 ! fakesink")
    pipe.set_state(Gst.State.PAUSED)
    pipe.get_state(10 * Gst.SECOND)
    msg = pipe.get_bus().pop_filtered(Gst.MessageType.WARNING)
    pipe.set_state(Gst.State.NULL)
    assert msg is not None, "no warning"
    err, _ = msg.parse_warning()
    assert "no camera calibration" in err.message, err.message
    assert err.domain == "gst-resource-error-quark" and err.code == int(Gst.ResourceError.SETTINGS), (err.domain, err.code)


def test_a_malformed_file_is_settings_naming_file_and_line(tmp_path):
    f = tmp_path / "cam.yml"
    f.write_text("%YAML:1.0\ncamera_matrix: [1, 2\n")
    ret, err = start(f"videotestsrc num-buffers=1 ! uwpose calibration={f} ! fakesink")
    assert ret == Gst.StateChangeReturn.FAILURE, (ret, err)
    assert err[1] == int(Gst.ResourceError.SETTINGS) and str(f) in err[2] and "line 2" in err[2], err


CAPS_REFUSED = [
    ("uwclahe", "video/x-raw,format=GRAY8,width=4,height=4", "tile grid 8x8 is finer than the 4x4 frame"),
    ("aruco3detect min-side-length-canonical=1024", "video/x-raw,format=GRAY8,width=320,height=240",
     "min-side-length-canonical 1024 does not fit a 320x240 frame"),
]


@pytest.mark.parametrize("element,caps,text", CAPS_REFUSED)
def test_settings_that_cannot_work_on_the_caps_are_refused_before_the_first_frame(element, caps, text):
    pipe = Gst.parse_launch(f"videotestsrc num-buffers=3 ! {caps} ! {element} ! fakesink name=sink signal-handoffs=true")
    frames = []
    pipe.get_by_name("sink").connect("handoff", lambda *a: frames.append(1))
    pipe.set_state(Gst.State.PLAYING)
    msg = pipe.get_bus().timed_pop_filtered(10 * Gst.SECOND, Gst.MessageType.ERROR | Gst.MessageType.EOS)
    pipe.set_state(Gst.State.NULL)
    assert msg is not None and msg.type == Gst.MessageType.ERROR, "no error"
    err, _ = msg.parse_error()
    assert err.domain == "gst-resource-error-quark" and err.code == int(Gst.ResourceError.SETTINGS), err.message
    assert text in err.message, err.message
    assert frames == [], "a frame went through"


@pytest.mark.parametrize("element,caps,text", CAPS_REFUSED)
def test_settings_that_cannot_work_on_the_caps_are_posted_once_not_for_every_retry_of_the_caps(element, caps, text):
    # No format: upstream tries one after another, each refused for the same reason.
    caps = re.sub(r"format=\w+,", "", caps)
    pipe = Gst.parse_launch(f"videotestsrc ! {caps} ! {element} ! fakesink")
    bus = pipe.get_bus()
    pipe.set_state(Gst.State.PLAYING)
    first = bus.timed_pop_filtered(10 * Gst.SECOND, Gst.MessageType.ERROR)
    time.sleep(1)  # upstream's retries (7 errors posted before)
    errors = [first] if first else []
    while (msg := bus.pop_filtered(Gst.MessageType.ERROR)) is not None:  # before NULL flushes the bus
        errors.append(msg)
    pipe.set_state(Gst.State.NULL)
    texts = [m.parse_error()[0].message for m in errors if m.src.get_name().startswith(element.split()[0])]
    assert len(texts) == 1 and text in texts[0], texts  # (videotestsrc adds its not-negotiated error)
    # Started again, the same refusal is posted again (once).
    pipe.set_state(Gst.State.PLAYING)
    again = bus.timed_pop_filtered(10 * Gst.SECOND, Gst.MessageType.ERROR)
    pipe.set_state(Gst.State.NULL)
    assert again is not None and text in again.parse_error()[0].message


def test_in_range_values_that_opencv_refuses_are_out_of_range_now():
    e = Gst.ElementFactory.make("arucodetect")
    for p in ("min-marker-perimeter-rate", "max-marker-perimeter-rate", "polygonal-approx-accuracy-rate"):
        assert e.find_property(p).minimum > 0, p


# -- arucodetect / aruco3detect: integer and boolean properties (issue 14) --------------------

def board_png(path):
    from aruco_markers import board_png as draw
    draw(path)


@pytest.mark.parametrize("name", ["arucodetect", "aruco3detect"])
def test_integer_and_boolean_detector_parameters_are_stored_as_set(name):
    e = Gst.ElementFactory.make(name)
    assert e.find_property("adaptive-thresh-win-size-min").value_type == GObject.TYPE_INT
    assert e.find_property("marker-border-bits").value_type == GObject.TYPE_INT
    assert e.find_property("detect-inverted-marker").value_type == GObject.TYPE_BOOLEAN
    pipe = Gst.parse_launch_full(f"{name} adaptive-thresh-win-size-min=5 marker-border-bits=2 "
                                 "detect-inverted-marker=true", None, Gst.ParseFlags.FATAL_ERRORS)
    el = pipe if pipe.get_factory() else pipe.get_children()[0]
    assert el.get_property("adaptive-thresh-win-size-min") == 5
    assert el.get_property("marker-border-bits") == 2
    assert el.get_property("detect-inverted-marker") is True


@pytest.mark.parametrize("settings", [
    "adaptive-thresh-win-size-min=13 adaptive-thresh-win-size-max=13",
    "adaptive-thresh-win-size-min=13 adaptive-thresh-win-size-max=23 adaptive-thresh-win-size-step=10",
    "min-side-length-canonical=16",
    "adaptive-thresh-win-size-min=5 detect-inverted-marker=true",
])
def test_the_settings_docs_aruco3detect_recommends_run_and_find_the_markers(tmp_path, settings):
    sys.path.insert(0, os.path.join(ROOT, "pipelines"))
    import uwmessages
    png = tmp_path / "board.png"
    board_png(png)
    got = []
    uwmessages.run(f"filesrc location={png} ! pngdec ! videoconvert ! imagefreeze num-buffers=2 ! "
                   f"aruco3detect {settings} post-messages=true ! fakesink", lambda n, m: got.append(m))
    assert len(got) == 2
    assert sorted(k["id"] for k in got[0]["markers"]) == [10, 11, 12, 13]


# -- properties changed from another thread while buffers flow --------------------------------

def controllable_values(p):
    """Two in-range values to alternate between (valid together with the defaults)."""
    t = p.value_type
    if t == GObject.TYPE_BOOLEAN:
        return [True, False]
    if t in NUMERIC:
        d = p.default_value
        span = p.maximum - p.minimum
        step = min(span / 4, max(1, abs(d) * 0.2)) if t in pt._INT_TYPES else min(span / 4, max(0.1, abs(d) * 0.2))
        other = d + step if d + step <= p.maximum else d - step
        if t in pt._INT_TYPES:
            other = int(round(other))
        return [d, other]
    return []


STRESS_CHAINS = {  # what each element needs around it to run
    "uwpose": "arucodetect ! uwpose approximate-fov=60",
    "uwoverlay": "arucodetect ! uwpose approximate-fov=60 board=baiae ! uwoverlay",
    "uwcountsink": None, "uwscenesrc": None,
    "apriltagdetect": "apriltagdetect threads=4",
}
# Values whose sweep would make the settings impossible (an error is then the right answer).
STRESS_SKIP = {"uwmedian": {"window"}, "uwwb": {"black-percentile", "white-percentile"},
               "uwmbwb": {"black-percentile", "white-percentile"}, "uwaruco": {"window-small"},
               "arucodetect": {"adaptive-thresh-win-size-min", "adaptive-thresh-win-size-max"},
               "aruco3detect": {"adaptive-thresh-win-size-min", "adaptive-thresh-win-size-max",
                                "min-side-length-canonical"}}


def stress(name, seconds, period=0.001):
    chain = STRESS_CHAINS.get(name, name)
    if chain is None:
        pytest.skip(f"{name} is a source/sink: its properties are read at start (READY)")
    pipe = Gst.parse_launch(f"videotestsrc is-live=false num-buffers=-1 pattern=ball ! "
                            f"video/x-raw,format=I420,width=320,height=240 ! {chain} ! fakesink sync=false")
    target = [c for c in pipe.iterate_recurse() if c.get_factory() and c.get_factory().get_name() == name][0]
    props = [p for p in writable(target) if p.flags & Gst.PARAM_MUTABLE_PLAYING and controllable_values(p)
             and p.name not in STRESS_SKIP.get(name, set())]
    stop = threading.Event()
    changes = [0]

    def hammer():
        i = 0
        while not stop.is_set():
            for p in props:
                vals = [1, 4] if p.name == "threads" else controllable_values(p)
                target.set_property(p.name, vals[i % 2])
                changes[0] += 1
            i += 1
            time.sleep(period)

    pipe.set_state(Gst.State.PLAYING)
    t = threading.Thread(target=hammer)
    t.start()
    msg = pipe.get_bus().timed_pop_filtered(int(seconds * Gst.SECOND), Gst.MessageType.ERROR)
    stop.set()
    t.join()
    # Buffers flow once the hammering stops (a deadlock would not let them): waited for,
    # not timed, since a change may cost a frame seconds on a loaded machine (apriltagdetect
    # rebuilds its decode table for every max-hamming change it sees).
    deadline = time.monotonic() + 60
    pos = pipe.query_position(Gst.Format.TIME)[1]
    while msg is None and pos <= 0 and time.monotonic() < deadline:
        msg = pipe.get_bus().timed_pop_filtered(Gst.SECOND // 10, Gst.MessageType.ERROR)
        pos = pipe.query_position(Gst.Format.TIME)[1]
    pipe.set_state(Gst.State.NULL)
    assert msg is None, msg.parse_error()[0].message
    assert pos > 0, "no buffer flowed"
    return len(props), changes[0]


@pytest.mark.parametrize("name", ELEMENTS)
def test_every_property_changed_from_another_thread_while_buffers_flow_breaks_nothing(name):
    n, changes = stress(name, float(os.environ.get("UW_PROPERTY_STRESS_SECONDS", "1.5")))
    assert changes >= n


def test_apriltagdetect_survives_quad_sigma_changed_every_millisecond_at_four_threads():
    pipe = Gst.parse_launch("videotestsrc num-buffers=-1 pattern=ball ! video/x-raw,format=GRAY8,width=640,height=480 "
                            "! apriltagdetect name=d threads=4 ! fakesink sync=false")
    d = pipe.get_by_name("d")
    stop = threading.Event()

    def hammer():
        i = 0
        while not stop.is_set():
            d.set_property("quad-sigma", 0.8 if i % 2 else 0.0)
            if i % 10 == 0:  # changeable only in READY: refused while playing, changes nothing
                d.set_property("threads", 1 if i % 20 else 4)
            i += 1
            time.sleep(0.001)

    pipe.set_state(Gst.State.PLAYING)
    t = threading.Thread(target=hammer)
    t.start()
    msg = pipe.get_bus().timed_pop_filtered(int(float(os.environ.get("UW_PROPERTY_STRESS_SECONDS", "3")) * Gst.SECOND),
                                            Gst.MessageType.ERROR)
    stop.set()
    t.join()
    pipe.set_state(Gst.State.NULL)
    assert msg is None, msg.parse_error()[0].message


# -- uwcountsink: one family under OpenCV's and libapriltag's names ---------------------------

DATA = os.path.join(ROOT, "..", "shared", "data")


@pytest.mark.parametrize("native,prefix,cv_name", [("tag36h11", "tag36_11", "DICT_APRILTAG_36h11"),
                                                   ("tag25h9", "tag25_09", "DICT_APRILTAG_25h9"),
                                                   ("tag16h5", "tag16_05", "DICT_APRILTAG_16h5")])
def test_opencvs_apriltag_dictionary_reads_libapriltags_canonical_bitmaps_as_the_same_ids_half_a_turn_on(native, prefix, cv_name):
    # The fact canonical_family/corner_shift (lib/core/uwar/score/match.hpp) rest on, on
    # AprilRobotics' own bitmaps: OpenCV's first corner is the printed bottom-right.
    cv2 = pytest.importorskip("cv2")
    import numpy as np
    folder = os.path.join(DATA, "markers", "tagimgs")
    if not os.path.isdir(folder):
        pytest.skip(f"{folder} absent (the shared test data, see /work/shared/data/README.md)")
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, cv_name))
    for i in range(5):
        img = cv2.imread(os.path.join(folder, f"{prefix}_{i:05d}.png"), cv2.IMREAD_GRAYSCALE)
        n = img.shape[0]  # one pixel per cell, the white border included
        big = cv2.copyMakeBorder(cv2.resize(img, (30 * n, 30 * n), interpolation=cv2.INTER_NEAREST),
                                 60, 60, 60, 60, cv2.BORDER_CONSTANT, value=255)
        corners, ids, _ = cv2.aruco.detectMarkers(big, d)
        assert ids is not None and ids.ravel().tolist() == [i], (native, i, ids)
        lo, hi = 60 + 30 - 0.5, 60 + 30 * (n - 1) - 0.5  # the black square's outer corners
        want = np.array([[hi, hi], [lo, hi], [lo, lo], [hi, lo]])  # printed BR, BL, TL, TR
        assert np.abs(corners[0][0] - want).max() <= 1.5, (native, i, corners[0][0].tolist())


@pytest.mark.parametrize("drawn,detector", [("tag36h11", "arucodetect dictionary=DICT_APRILTAG_36h11"),
                                            ("DICT_APRILTAG_36h11", "apriltagdetect dictionary=tag36h11")])
def test_uwcountsink_scores_markers_found_under_the_other_librarys_name_of_their_family(tmp_path, drawn, detector):
    summary = tmp_path / "summary.json"
    lines = tmp_path / "frames.jsonl"
    r = subprocess.run(["gst-launch-1.0", "-q", "uwscenesrc", f"dictionary={drawn}", "num-buffers=5", "!",
                        "video/x-raw,width=1280,height=960", "!", "videoconvert", "!", *detector.split(), "!",
                        "uwcountsink", f"summary-location={summary}", f"location={lines}"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    import json
    s = json.load(open(summary))
    found = sum(len(json.loads(line)["markers"]) for line in open(lines))
    assert found >= 10, s  # 30 truth markers over the 5 frames (arucodetect finds 15, apriltagdetect 30)
    assert s["tp"] == found and s["fp"] == 0, s  # was tp 0, every detection a false positive
    assert s["corner_rmse"] < 2, s
    families = {m["family"] for line in open(lines) for m in json.loads(line)["markers"]}
    assert families == {detector.split("=")[1]}, families  # reported as the detector named them


def test_uwauto_arms_refused_while_playing_read_back_the_arms_in_force_with_a_warning():
    pipe = Gst.parse_launch("videotestsrc is-live=true ! video/x-raw,format=GRAY8,width=64,height=48 ! "
                            "uwauto name=a arms=none,clahe2 ! fakesink")
    a = pipe.get_by_name("a")
    bus = pipe.get_bus()
    pipe.set_state(Gst.State.PLAYING)
    assert pipe.get_state(10 * Gst.SECOND)[0] == Gst.StateChangeReturn.SUCCESS
    try:
        a.set_property("arms", "foo")
        a.set_property("initial", "deblur4")
        msg = bus.timed_pop_filtered(5 * Gst.SECOND, Gst.MessageType.WARNING | Gst.MessageType.ERROR)
        assert msg is not None and msg.type == Gst.MessageType.WARNING, msg
        err, _ = msg.parse_warning()
        assert err.domain == "gst-resource-error-quark" and err.code == int(Gst.ResourceError.SETTINGS), err.message
        assert "foo" in err.message and "keeping arms 'none,clahe2'" in err.message, err.message
        assert a.get_property("arms") == "none,clahe2"  # was "foo", the old arms in force
        assert a.get_property("initial") == "none"
        a.set_property("arms", "clahe2,stretch")  # a valid change still applies while playing
        time.sleep(0.3)
        assert a.get_property("arms") == "clahe2,stretch"
    finally:
        pipe.set_state(Gst.State.NULL)


@pytest.mark.parametrize("caps", ["width=15,height=16", "width=16,height=8193", "framerate=0/1"])
def test_uwscenesrc_caps_outside_16_to_8192_pixels_or_a_positive_rate_are_refused_at_link(caps):
    # The template says what set_caps takes (docs/uwscenesrc.md, Caps): refused at link as
    # GStreamer refuses any caps an element cannot take (was RESOURCE/SETTINGS or CORE/NEGOTIATION
    # from set_caps).
    with pytest.raises(GLib.Error, match="could not link"):
        Gst.parse_launch(f"uwscenesrc num-buffers=1 ! video/x-raw,{caps} ! fakesink")
    tmpl = Gst.ElementFactory.find("uwscenesrc").get_static_pad_templates()[0].get_caps()
    assert tmpl.is_subset(Gst.Caps.from_string(
        "video/x-raw,width=[16,8192],height=[16,8192],framerate=[1/2147483647,2147483647/1]")), tmpl.to_string()


def test_uwscenesrc_an_odd_i420_size_is_core_negotiation():
    pipe = Gst.parse_launch("uwscenesrc num-buffers=1 ! video/x-raw,format=I420,width=17,height=16 ! fakesink")
    pipe.set_state(Gst.State.PLAYING)
    msg = pipe.get_bus().timed_pop_filtered(10 * Gst.SECOND, Gst.MessageType.ERROR | Gst.MessageType.EOS)
    pipe.set_state(Gst.State.NULL)
    assert msg is not None and msg.type == Gst.MessageType.ERROR
    err, _ = msg.parse_error()
    assert err.domain == "gst-core-error-quark" and err.code == int(Gst.CoreError.NEGOTIATION), err.message
    assert "even frame size" in err.message
