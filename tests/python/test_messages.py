"""The 'uw-markers' bus message read from Python, as docs/metadata.md shows."""
import os
import sys

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
sys.path.insert(0, os.path.join(ROOT, "pipelines"))
sys.path.insert(0, os.path.dirname(__file__))

import uwmessages  # noqa: E402
from aruco_markers import board_png  # noqa: E402


@pytest.mark.parametrize("detector", ["arucodetect", "aruco3detect"])
def test_markers_message_in_python(tmp_path, detector):
    png = tmp_path / "board.png"
    board_png(png)
    got = []
    uwmessages.run(f"filesrc location={png} ! pngdec ! videoconvert ! imagefreeze num-buffers=3 ! "
                   f"{detector} post-messages=true ! fakesink",
                   lambda name, m: got.append(m))
    assert [m["frame"] for m in got] == [0, 1, 2]
    for m in got:
        assert m["detector"] == detector
        assert (m["width"], m["height"]) == (640, 480)
        assert sorted(k["id"] for k in m["markers"]) == [10, 11, 12, 13]
        for k in m["markers"]:
            assert k["family"] == "DICT_6X6_50"
            assert len(k["corners"]) == 4
            # TL of marker 10 is at (80, 60) in the picture we drew
            if k["id"] == 10:
                assert abs(k["corners"][0][0] - 80) <= 1 and abs(k["corners"][0][1] - 60) <= 1


def test_error_names_the_dictionary():
    with pytest.raises(RuntimeError, match="DICT_NOPE"):
        uwmessages.run("videotestsrc num-buffers=1 ! arucodetect dictionary=DICT_NOPE ! fakesink")


def test_c_example_reads_the_meta(tmp_path):
    """docs/examples/read_markers.c, built by meson, reads the UwMarkerMeta from C."""
    import subprocess
    exe = os.path.join(os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build")), "tests", "read_markers")
    png = tmp_path / "board.png"
    board_png(png)
    out = subprocess.run([exe, str(png)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "4 markers" in out.stdout
    for i in (10, 11, 12, 13):
        assert f"arucodetect id {i} DICT_6X6_50" in out.stdout
