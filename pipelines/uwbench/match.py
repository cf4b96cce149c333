"""Matching detections to a truth file, by the rules of uwcountsink (lib/core
uwar/score/match.hpp): same family (canonical_family) and id, mean corner distance <= max_distance,
closest pairs first; the rest are false positives and misses."""
import math


def mean_corner_distance(a, b, shift=0):
    """b's corner k is a's (k + shift) % 4 (corner_shift)."""
    return sum(math.hypot(a[2 * ((k + shift) % 4)] - b[2 * k], a[2 * ((k + shift) % 4) + 1] - b[2 * k + 1])
               for k in range(4)) / 4


def quad_size_px(c):
    area2 = sum(c[2 * k] * c[2 * ((k + 1) % 4) + 1] - c[2 * ((k + 1) % 4)] * c[2 * k + 1] for k in range(4))
    return math.sqrt(abs(area2) / 2)


def canonical_family(family):
    """The name matching compares (uwar::score::canonical_family): OpenCV's DICT_APRILTAG_16h5,
    _25h9 and _36h11 are libapriltag's tag16h5, tag25h9, tag36h11 (the same codes and ids, read
    half a turn apart: corner_shift)."""
    if family and family.startswith("DICT_APRILTAG_") and family[14:] in ("16h5", "25h9", "36h11"):
        return "tag" + family[14:]
    return family


def corner_shift(detection_family, truth_family):
    """Detection corner k is truth corner (k + shift) % 4; -1 for different families."""
    if detection_family == truth_family:
        return 0
    return 2 if canonical_family(detection_family) == canonical_family(truth_family) else -1


def match_frame(truth, detections, max_distance):
    """truth, detections: lists of {"family", "id", "corners"}. Returns the "truth"
    section uwcountsink writes in its lines."""
    pairs = []
    for t, tm in enumerate(truth):
        for d, dm in enumerate(detections):
            shift = corner_shift(dm["family"], tm["family"]) if tm["id"] == dm["id"] else -1
            if shift >= 0:
                e = mean_corner_distance(tm["corners"], dm["corners"], shift)
                if e <= max_distance:
                    pairs.append((e, t, d, shift))
    pairs.sort()
    t2d, d2t, err, shifts = {}, {}, {}, {}
    for e, t, d, shift in pairs:
        if t not in t2d and d not in d2t:
            t2d[t], d2t[d], err[t], shifts[t] = d, t, e, shift
    sq = sum((truth[t]["corners"][(k + 2 * shifts[t]) % 8] - detections[d]["corners"][k]) ** 2
             for t, d in t2d.items() for k in range(8))
    markers = [dict(family=m["family"], id=m["id"], corners=m["corners"], size_px=quad_size_px(m["corners"]),
                    found=t in t2d, corner_error=err.get(t)) for t, m in enumerate(truth)]
    return {"tp": len(t2d), "fp": len(detections) - len(t2d), "misses": len(truth) - len(t2d),
            "markers": markers, "squared_corner_error": sq, "n_corners": 4 * len(t2d)}


def _truth_marker(m):
    """A checked marker with flat corners [x0, y0, .. x3, y3]; uwscenesrc writes them as
    four [x, y] pairs, other truth files flat."""
    if not isinstance(m, dict) or not isinstance(m.get("family"), str):
        raise ValueError("a marker needs a string 'family'")
    if not isinstance(m.get("id"), int) or isinstance(m["id"], bool):
        raise ValueError(f"marker id must be an integer, got {m.get('id')!r}")
    c = m.get("corners")
    if isinstance(c, list) and len(c) == 4 and all(isinstance(p, list) and len(p) == 2 for p in c):
        c = [v for p in c for v in p]
    if not (isinstance(c, list) and len(c) == 8 and
            all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in c)):
        raise ValueError(f"marker {m['id']}: corners must be 4 [x, y] pairs or 8 finite numbers")
    return dict(m, corners=[float(v) for v in c])


def load_truth(path):
    """Truth JSONL: one line per frame, {"frame": N, "markers": [{family, id, corners}]};
    corners flat or as [x, y] pairs. Raises ValueError "FILE: line N: ..." for a bad line
    (not UTF-8, not JSON, a frame given twice)."""
    import json
    by_frame, first_line = {}, {}
    with open(path, "rb") as f:
        for n, raw in enumerate(f, 1):
            try:
                line = raw.decode("utf-8")
                if not line.strip():
                    continue
                rec = json.loads(line)
                frame = rec["frame"]
                if not isinstance(frame, int) or isinstance(frame, bool) or frame < 0:
                    raise ValueError(f"frame must be a non-negative integer, got {frame!r}")
                markers = rec.get("markers", [])
                if not isinstance(markers, list):
                    raise ValueError("'markers' must be a list")
                if frame in by_frame:
                    raise ValueError(f"frame {frame} again (first on line {first_line[frame]})")
                first_line[frame] = n
                by_frame[frame] = [_truth_marker(m) for m in markers]
            except UnicodeDecodeError:
                raise ValueError(f"{path}: line {n}: not a truth record (not UTF-8 text)") from None
            except (ValueError, KeyError, TypeError, AttributeError) as e:
                raise ValueError(f"{path}: line {n}: not a truth record ({e})") from None
    return by_frame
