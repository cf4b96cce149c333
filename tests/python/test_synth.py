"""./uwar synth --seconds 2: every environment's files decode with decodebin to the right
size, rate and frame count, and each truth file has one line per frame, matching by index."""
import json
import os
import subprocess
import sys
from fractions import Fraction

import pytest

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
SECONDS = 2

# file, width, height, rate
EXPECTED = [
    ("env1.mp4", 1920, 1080, Fraction(30000, 1001)),
    ("env2.ts", 1920, 1080, Fraction(30, 1)),
    ("env3.mp4", 1920, 1440, Fraction(24, 1)),
    ("env4-1080p.mp4", 1920, 1080, Fraction(30, 1)),
    ("env4-720p.y4m", 1280, 720, Fraction(30, 1)),
]


def plugin_env():
    env = dict(os.environ)
    env["GST_PLUGIN_PATH"] = os.path.join(BUILD, "plugins")
    env["GST_REGISTRY"] = os.path.join(BUILD, "tests", "registry-synth.bin")
    return env


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    # synth.py directly (./uwar synth would also build, which ./uwar test has done).
    r = subprocess.run([sys.executable, os.path.join(ROOT, "pipelines", "synth.py"), "--seconds",
                        str(SECONDS), "--out", str(out)], env=plugin_env(), capture_output=True,
                       text=True, timeout=1200)
    assert r.returncode == 0, r.stderr
    return out


def decode(path):
    """Frames, width, height and rate of a file decoded by decodebin."""
    Gst.init(None)
    pipe = Gst.parse_launch(f'filesrc location="{path}" ! decodebin ! video/x-raw ! appsink name=sink '
                            'sync=false emit-signals=false')
    sink = pipe.get_by_name("sink")
    pipe.set_state(Gst.State.PLAYING)
    frames, caps, pts = 0, None, []
    while True:
        sample = sink.emit("try-pull-sample", 30 * Gst.SECOND)
        if sample is None:
            break
        frames += 1
        caps = caps or sample.get_caps()
        pts.append(sample.get_buffer().pts)
    bus = pipe.get_bus()
    err = bus.pop_filtered(Gst.MessageType.ERROR)
    pipe.set_state(Gst.State.NULL)
    assert err is None, err.parse_error()
    assert caps is not None, f"{path}: no frame decoded"
    s = caps.get_structure(0)
    ok, num, den = s.get_fraction("framerate")
    return frames, s.get_int("width")[1], s.get_int("height")[1], Fraction(num, den) if ok and den else None, pts


@pytest.mark.parametrize("name,width,height,rate", EXPECTED)
def test_synth_file_decodes_with_truth(synth_dir, name, width, height, rate):
    path = synth_dir / name
    assert path.exists(), f"{path} missing: {sorted(os.listdir(synth_dir))}"
    frames, w, h, r, pts = decode(str(path))
    expected_frames = round(SECONDS * rate)
    assert (w, h) == (width, height)
    # Containers may store the rate as a fraction of their own timescale.
    if r:
        assert abs(float(r) - float(rate)) < 1e-3, f"{name}: rate {r}, expected {rate}"
    else:
        gaps = [b - a for a, b in zip(pts, pts[1:])]
        assert abs(sorted(gaps)[len(gaps) // 2] / 1e9 - 1 / float(rate)) < 1e-3
    assert frames == expected_frames, f"{name}: {frames} frames decoded, expected {expected_frames}"
    truth = synth_dir / (name.rsplit(".", 1)[0] + ".truth.jsonl")
    lines = truth.read_text().splitlines()
    assert len(lines) == frames
    for i, line in enumerate(lines):
        t = json.loads(line)
        assert t["frame"] == i
        assert t["pts"] == round(i * 1e9 / float(rate)) or abs(t["pts"] - i * 1e9 / float(rate)) < 1
        assert len(t["camera"]["matrix"]) == 9
        for m in t["markers"]:
            assert len(m["corners"]) == 4 and 0 <= m["visible"] <= 1 and m["distance"] > 0
    assert any(json.loads(l)["markers"] for l in lines), "no marker in front of the camera"


def test_synth_into_a_folder_it_cannot_make_is_a_clear_error_not_a_traceback(tmp_path):
    # Found by a new user: --out /proc/x ended in FileNotFoundError's traceback.
    r = subprocess.run([sys.executable, os.path.join(ROOT, "pipelines", "synth.py"), "--env", "env4",
                        "--seconds", "1", "--out", "/proc/uwar-synth"], env=plugin_env(), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "--out /proc/uwar-synth: cannot write there" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_an_interrupted_synth_leaves_no_file_that_looks_whole(tmp_path):
    # Found by a new user: Ctrl-C left a 0-byte env4-1080p.mp4 and a partial truth file under
    # their final names (and a KeyboardInterrupt traceback).
    import signal
    import time
    p = subprocess.Popen([sys.executable, os.path.join(ROOT, "pipelines", "synth.py"), "--env", "env4",
                          "--seconds", "20", "--out", str(tmp_path)], env=plugin_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while not any(f.endswith(".part") for f in os.listdir(tmp_path)) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # frames being written
    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    assert os.listdir(tmp_path) == [], os.listdir(tmp_path)
