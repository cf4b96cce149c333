#!/usr/bin/python3
"""Reads UwMarkerMeta in a pad probe with gi alone (the Uwar-1.0 typelib), no C, no messages.

    GI_TYPELIB_PATH=build/lib LD_LIBRARY_PATH=build/lib /usr/bin/python3 docs/examples/read_markers.py \
        "uwscenesrc num-buffers=3 target=baiae ! uwaruco ! uwpose approximate-fov=60 board=baiae ! fakesink name=sink"

(installed with `--prefix=/usr`, see README: neither variable is needed). Prints one line per marker and per board.
"""
import sys

import gi
gi.require_version("Gst", "1.0")
gi.require_version("Uwar", "1.0")
from gi.repository import Gst, Uwar  # noqa: E402


def on_buffer(pad, info):
    buf = info.get_buffer()
    meta = Uwar.buffer_get_marker_meta(buf, None)  # the newest detection meta, or None
    if meta is None:
        print("frame without markers meta")
        return Gst.PadProbeReturn.OK
    print(f"frame {meta.frame} {meta.detector()} {meta.width}x{meta.height}: "
          f"{meta.n_markers()} markers, detected in {meta.detect_time_us} us")
    for i in range(meta.n_markers()):
        m = meta.get_marker(i)
        corners = [m.get_corner(k) for k in range(4)]
        line = f"  marker {m.id} {m.family()} hamming {m.hamming} confidence {m.confidence:.1f} " \
               f"corners {[(round(x, 1), round(y, 1)) for x, y in corners]}"
        has_pose, rvec, tvec = m.get_pose()
        if has_pose:
            line += f" tvec {[round(t, 3) for t in tvec]}"
        print(line)
    for b in range(meta.n_boards()):
        board = meta.get_board(b)
        print(f"  board {board.name()} {board.n_markers} markers tvec {[round(t, 3) for t in board.tvec]}")
    return Gst.PadProbeReturn.OK


def main(description):
    Gst.init(None)
    pipeline = Gst.parse_launch(description)
    pipeline.get_by_name("sink").get_static_pad("sink").add_probe(Gst.PadProbeType.BUFFER, on_buffer)
    pipeline.set_state(Gst.State.PLAYING)
    msg = pipeline.get_bus().timed_pop_filtered(Gst.CLOCK_TIME_NONE, Gst.MessageType.EOS | Gst.MessageType.ERROR)
    pipeline.set_state(Gst.State.NULL)
    if msg.type == Gst.MessageType.ERROR:
        print("error:", msg.parse_error()[0].message, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else
                  "uwscenesrc num-buffers=3 target=baiae ! uwaruco ! uwpose approximate-fov=60 board=baiae ! "
                  "fakesink name=sink"))
