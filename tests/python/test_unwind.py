"""An element's error at start is an error, not a crash, in an application that imported
OpenCV's Python module first.

`import cv2` before GStreamer put libunwind.so.8 (a dependency of libgstreamer) into the global
symbol scope, so the plugin's `_Unwind_Resume` bound to libunwind's while libstdc++ raises with
libgcc_s's unwinder: the first C++ exception with cleanups in the plugin (uwaruco refusing a
threshold window of 1) killed the process (SIGSEGV/SIGABRT). The plugin now links its unwinder
statically (-static-libgcc, plugins/meson.build). Each case runs in a fresh interpreter, so the
import order is the application's, not the test session's.
"""
import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import cv2  # first, as an application that uses OpenCV does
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


@pytest.mark.parametrize("element,text", [
    ("uwaruco window-small=1", "threshold window 1"),
    ("uwmedian window=4", "must be odd"),
    ("uwpose", "no camera calibration"),
])
def test_an_impossible_setting_after_import_cv2_is_an_error_not_a_crash(element, text):
    r = subprocess.run([sys.executable, "-c", SCRIPT % element], capture_output=True, text=True,
                       timeout=60, env=os.environ.copy())
    assert r.returncode == 0, f"{element}: the process died (exit {r.returncode}): {r.stderr[-400:]}"
    assert r.stdout.startswith("failure"), r.stdout
    assert text in r.stdout, r.stdout
