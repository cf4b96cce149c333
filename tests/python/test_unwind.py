"""An element's error at start is an error, not a crash, whatever the application loaded
first.

libstdc++ raises every C++ exception with the unwinder its relocations were bound to when it was
loaded: libgcc_s's, or libunwind.so.8's (a dependency of libgstreamer) when that was in the
global scope already. The plugin's landing pads must resume with the same one. Two orders
crashed: Python after `import cv2` (the plugin's _Unwind_Resume bound to libunwind's, libstdc++
raising with libgcc_s's: SIGSEGV), and, once the plugin linked libgcc statically to fix that,
gst-launch-1.0 and Python without cv2 (libstdc++ raising with libunwind's, the plugin resuming
with its own libgcc: SIGABRT in every start-up error with cleanups, found by a new user). The
plugin now resumes through libstdc++'s own unwinder (plugins/unwind_bridge.cpp). Each case runs
in a fresh process, so the load order is the application's, not the test session's.
"""
import os
import subprocess
import sys

import pytest

SCRIPT = r"""
%s
import gi
gi.require_version("Gst", "1.0")
from gi.repository import Gst
Gst.init(None)
pipe = Gst.parse_launch("videotestsrc num-buffers=1 ! video/x-raw,width=64,height=48 ! %s ! fakesink")
ret = pipe.set_state(Gst.State.PAUSED)
if ret == Gst.StateChangeReturn.ASYNC:
    ret = pipe.get_state(10 * Gst.SECOND)[0]
msg = pipe.get_bus().pop_filtered(Gst.MessageType.ERROR)
pipe.set_state(Gst.State.NULL)
print(ret.value_nick, msg.parse_error()[0].message if msg else "no error")
"""


CASES = [
    ("uwaruco window-small=1", "window-small=1 is no threshold window"),
    ("uwmedian window=4", "must be odd"),
    ("uwpose", "no camera calibration"),
    ("uwscenesrc path=file", "trajectory-location"),  # thrown inside the renderer's constructor
]
FIRST = {"cv2 first": "import cv2  # first, as an application that uses OpenCV does",
         "GStreamer alone": "", "GStreamer, then cv2": "import gi, cv2"}


@pytest.mark.parametrize("element,text", CASES)
@pytest.mark.parametrize("first", list(FIRST))
def test_an_impossible_setting_is_an_error_not_a_crash_in_python_whatever_was_imported_first(first, element, text):
    source = element.startswith("uwscenesrc")
    script = SCRIPT % (FIRST[first], element)
    if source:
        script = script.replace("videotestsrc num-buffers=1 ! video/x-raw,width=64,height=48 ! " + element,
                                element + " num-buffers=1")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=60, env=os.environ.copy())
    assert r.returncode == 0, f"{element}: the process died (exit {r.returncode}): {r.stderr[-400:]}"
    assert r.stdout.startswith("failure"), r.stdout
    assert text in r.stdout, r.stdout


@pytest.mark.parametrize("element,text", CASES)
def test_an_impossible_setting_is_an_error_not_a_crash_in_gst_launch(element, text):
    chain = [element.split()[0], "num-buffers=1", *element.split()[1:]] if element.startswith("uwscenesrc") else \
        ["videotestsrc", "num-buffers=1", "!", "video/x-raw,width=64,height=48", "!", *element.split()]
    r = subprocess.run(["gst-launch-1.0", *chain, "!", "fakesink"], capture_output=True, text=True,
                       timeout=60, env=os.environ.copy())
    assert r.returncode not in (-6, -11, 134, 139), f"{element}: gst-launch-1.0 died (exit {r.returncode}): {r.stderr[-400:]}"
    assert r.returncode != 0 and text in r.stdout + r.stderr, (r.returncode, r.stdout[-400:], r.stderr[-400:])
