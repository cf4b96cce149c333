"""Reading uwar's bus messages from Python (python3-gst-1.0, under /usr/bin/python3).

    markers = parse_markers(message.get_structure())

gives a dict per frame with the documented fields of the "uw-markers" message
(docs/metadata.md): frame, detector, width, height, timestamp and a list of markers,
each with id, family, corners (4 (x, y) pairs: TL, TR, BR, BL), hamming, confidence,
and rvec/tvec/quaternion (x, y, z, w)/reprojection-error/board when a pose element filled
them; detect-time-us (the detector's time on the frame); uwpose's boards (id, name,
markers, rvec, tvec, quaternion, reprojection-error).
"""

import gi

gi.require_version("Gst", "1.0")
from gi.repository import Gst  # noqa: E402


def _doubles(value):
    # GstValueArray comes through python3-gst as a Gst.ValueArray (iterable) or a list.
    return [float(v) for v in value]


def _structure_list(s, field):
    # python3-gst turns a GstValueList into a Gst.ValueList of Gst.Structure
    # (s.get_list() would lose the structures' type).
    return list(s.get_value(field)) if s.has_field(field) else []


def parse_markers(s):
    """The 'uw-markers' structure of an element message as plain Python data."""
    if s is None or s.get_name() != "uw-markers":
        return None
    out = {k: s.get_value(k) for k in ("frame", "detector", "width", "height", "timestamp",
                                       "stream-time", "running-time", "duration")}
    out["detect-time-us"] = s.get_value("detect-time-us") if s.has_field("detect-time-us") else None
    out["markers"] = []
    for m in _structure_list(s, "markers"):
        c = _doubles(m.get_value("corners"))
        marker = {
            "id": m.get_value("id"),
            "family": m.get_value("family"),
            "corners": [(c[2 * k], c[2 * k + 1]) for k in range(4)],
            "hamming": m.get_value("hamming"),
            "confidence": m.get_value("confidence"),
        }
        for key in ("rvec", "tvec", "quaternion"):
            if m.has_field(key):
                marker[key] = _doubles(m.get_value(key))
        for key in ("reprojection-error", "board"):
            if m.has_field(key):
                marker[key] = m.get_value(key)
        out["markers"].append(marker)
    if s.has_field("boards"):
        out["boards"] = []
        for b in _structure_list(s, "boards"):
            out["boards"].append({"id": b.get_value("id"), "markers": b.get_value("markers"),
                                  "name": b.get_value("name") if b.has_field("name") else None,
                                  "rvec": _doubles(b.get_value("rvec")),
                                  "tvec": _doubles(b.get_value("tvec")),
                                  "quaternion": _doubles(b.get_value("quaternion")),
                                  "reprojection-error": b.get_value("reprojection-error")})
    return out


def run(description, on_markers=None, timeout_s=600):
    """Runs a launch description to EOS; calls on_markers(element_name, parsed) for every
    'uw-markers' message. Raises RuntimeError with GStreamer's message on an error."""
    Gst.init(None)
    pipeline = Gst.parse_launch(description)
    bus = pipeline.get_bus()
    pipeline.set_state(Gst.State.PLAYING)
    try:
        while True:
            msg = bus.timed_pop_filtered(timeout_s * Gst.SECOND,
                                         Gst.MessageType.ERROR | Gst.MessageType.EOS |
                                         Gst.MessageType.ELEMENT)
            if msg is None:
                raise RuntimeError("timed out")
            if msg.type == Gst.MessageType.EOS:
                return
            if msg.type == Gst.MessageType.ERROR:
                err, dbg = msg.parse_error()
                raise RuntimeError(f"{err.message} ({dbg})")
            parsed = parse_markers(msg.get_structure())
            if parsed is not None and on_markers:
                on_markers(msg.src.get_name(), parsed)
    finally:
        pipeline.set_state(Gst.State.NULL)
