"""What #14 added for Python users: the typelib (UwMarkerMeta read with gi alone, as
docs/examples/read_markers.py does), the ROI metas' uw-marker param, and the messages'
detection time, quaternion and board name through pipelines/uwmessages.py."""
import math
import os
import subprocess
import sys

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
sys.path.insert(0, os.path.join(ROOT, "pipelines"))

import uwmessages  # noqa: E402

SCENE = ("uwscenesrc num-buffers=2 target=baiae path=approach environment=env1 turbidity=0 particles=0 "
         "! video/x-raw,width=640,height=480")


def gi_env():
    """The build folder's typelib and library, as an uninstalled checkout needs them."""
    env = dict(os.environ)
    lib = os.path.join(BUILD, "lib")
    env["GI_TYPELIB_PATH"] = lib + (":" + env["GI_TYPELIB_PATH"] if env.get("GI_TYPELIB_PATH") else "")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    return env


def test_typelib_example_reads_the_meta_with_gi_alone():
    """docs/examples/read_markers.py prints what the uw-markers message of the same frames says."""
    pipe = SCENE + " ! uwaruco ! uwpose approximate-fov=60 board=baiae ! fakesink name=sink"
    out = subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "docs", "examples", "read_markers.py"), pipe],
                         capture_output=True, text=True, timeout=120, env=gi_env())
    assert out.returncode == 0, out.stderr
    msgs = []
    uwmessages.run(SCENE + " ! uwaruco post-messages=true ! fakesink", lambda name, m: msgs.append(m))
    assert len(msgs) == 2
    lines = out.stdout.splitlines()
    frames = [line for line in lines if line.startswith("frame ")]
    assert len(frames) == 2
    assert frames[0].startswith("frame 0 uwaruco 640x480: 9 markers")
    for m in msgs:
        for k in m["markers"]:
            corners = [(round(x, 1), round(y, 1)) for x, y in k["corners"]]
            want = f"  marker {k['id']} DICT_6X6_50 hamming {k['hamming']} confidence {k['confidence']:.1f} corners {corners}"
            assert any(line.startswith(want) for line in lines), want
    boards = [line for line in lines if line.startswith("  board ")]
    assert len(boards) == 2 and all(b.startswith("  board baiae 9 markers") for b in boards)


def test_typelib_is_loadable_in_process():
    """A pad probe in this process: Uwar.buffer_get_marker_meta on the buffer, fields and methods."""
    code = r'''
import gi
gi.require_version("Gst", "1.0"); gi.require_version("Uwar", "1.0")
from gi.repository import Gst, Uwar
Gst.init(None)
p = Gst.parse_launch("%s ! uwaruco ! fakesink name=sink")
seen = []
def probe(pad, info):
    m = Uwar.buffer_get_marker_meta(info.get_buffer(), "uwaruco")
    seen.append((m.frame, m.width, m.height, m.n_markers(), sorted(m.get_marker(i).id for i in range(m.n_markers())),
                 m.detect_time_us > 0, Uwar.buffer_get_marker_meta(info.get_buffer(), "arucodetect") is None))
    return Gst.PadProbeReturn.OK
p.get_by_name("sink").get_static_pad("sink").add_probe(Gst.PadProbeType.BUFFER, probe)
p.set_state(Gst.State.PLAYING)
p.get_bus().timed_pop_filtered(60 * Gst.SECOND, Gst.MessageType.EOS | Gst.MessageType.ERROR)
p.set_state(Gst.State.NULL)
print(seen)
''' % SCENE
    out = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True, timeout=120, env=gi_env())
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str([(f, 640, 480, 9, list(range(9)), True, True) for f in (0, 1)])


def test_roi_meta_param_is_read_from_python():
    """roi-meta=true: each GstVideoRegionOfInterestMeta's uw-marker param, read with GstVideo."""
    code = r'''
import gi
gi.require_version("Gst", "1.0"); gi.require_version("GstVideo", "1.0")
from gi.repository import Gst, GstVideo
Gst.init(None)
p = Gst.parse_launch("%s ! uwaruco roi-meta=true ! fakesink name=sink")
rows = []
def probe(pad, info):
    buf = info.get_buffer()
    for roi_id in range(64):
        roi = GstVideo.buffer_get_video_region_of_interest_meta_id(buf, roi_id)
        if roi is None:
            continue
        s = roi.get_param("uw-marker")
        corners = list(s.get_value("corners"))
        rows.append((roi.id, s.get_value("family"), s.get_value("id"), s.get_value("hamming"),
                     round(s.get_value("confidence"), 3), len(corners), roi.x <= min(corners[0::2]) + 1))
    return Gst.PadProbeReturn.OK
p.get_by_name("sink").get_static_pad("sink").add_probe(Gst.PadProbeType.BUFFER, probe)
p.set_state(Gst.State.PLAYING)
p.get_bus().timed_pop_filtered(60 * Gst.SECOND, Gst.MessageType.EOS | Gst.MessageType.ERROR)
p.set_state(Gst.State.NULL)
print(repr(rows))
''' % SCENE
    out = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = eval(out.stdout)  # our own repr of tuples
    assert len(rows) == 18  # 9 markers on each of 2 frames
    for frame in (rows[:9], rows[9:]):
        assert sorted(r[0] for r in frame) == list(range(9))  # ROI ids unique per frame
        assert sorted(r[2] for r in frame) == list(range(9))  # marker ids in the param
        for roi_id, family, marker_id, hamming, conf, ncorners, inside in frame:
            assert family == "DICT_6X6_50" and hamming >= 0 and conf > 0 and ncorners == 8 and inside


def test_messages_carry_detect_time_quaternion_and_board_name():
    got = []
    uwmessages.run(SCENE + " ! uwaruco post-messages=true ! uwpose approximate-fov=60 board=baiae post-messages=true "
                   "! fakesink", lambda name, m: got.append((name, m)))
    det = [m for name, m in got if "boards" not in m]  # uwpose's message always has boards
    pose = [m for name, m in got if "boards" in m]
    assert len(det) == 2 and len(pose) == 2
    assert all(m["detect-time-us"] > 0 for m in det)
    board = pose[0]["boards"][0]
    assert board["name"] == "baiae"
    for item in [board] + pose[0]["markers"]:
        x, y, z, w = item["quaternion"]
        r = item["rvec"]
        angle = math.sqrt(sum(v * v for v in r))
        assert abs(x * x + y * y + z * z + w * w - 1) < 1e-9
        assert abs(w - math.cos(angle / 2)) < 1e-9
        assert all(abs(q - v / angle * math.sin(angle / 2)) < 1e-9 for q, v in zip((x, y, z), r))
