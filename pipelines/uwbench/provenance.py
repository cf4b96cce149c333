"""What a report's numbers came from: the build (uwar version, commit, dirty flag, library
versions) that keys the runs, and the machine and invocation that the report's head states."""
import hashlib
import json
import os
import platform
import subprocess
import sys


def _run(cmd, cwd=None):
    try:
        r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def _pkg_version(*names):
    for n in names:
        v = _run(["pkg-config", "--modversion", n])
        if v:
            return v
    return None


def _source_dir(build):
    try:
        with open(os.path.join(build, "meson-info", "meson-info.json")) as f:
            return json.load(f)["directories"]["source"]
    except (OSError, ValueError, KeyError):
        return os.environ.get("UWAR_ROOT")


def _uwar_version(build):
    try:
        with open(os.path.join(build, "meson-info", "intro-projectinfo.json")) as f:
            return json.load(f).get("version")
    except (OSError, ValueError):
        return None


def build_info(build):
    """The build the runs use. 'digest' keys runs and renders: a changed commit, a changed
    dirty tree (its diff), or another GStreamer/OpenCV/libapriltag gives other keys."""
    src = _source_dir(build)
    commit = _run(["git", "rev-parse", "HEAD"], cwd=src) if src else None
    status = _run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=src) if src else None
    dirty = bool(status) if status is not None else None
    diff_digest = None
    if dirty:
        diff = _run(["git", "diff", "HEAD"], cwd=src) or ""
        diff_digest = hashlib.sha256(diff.encode()).hexdigest()[:16]
    from uwbench.preflight import gst
    Gst = gst()
    info = {
        "uwar_version": _uwar_version(build),
        "commit": commit,
        "dirty": dirty,
        "diff_digest": diff_digest,
        "gstreamer": ".".join(str(v) for v in Gst.version()),
        "opencv": _pkg_version("opencv4", "opencv"),
        "apriltag": _pkg_version("apriltag"),
    }
    info["digest"] = hashlib.sha256(json.dumps(info, sort_keys=True).encode()).hexdigest()
    return info


def machine_info():
    model = None
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {"cpu": model or platform.processor() or "unknown", "cores": os.cpu_count(), "usable_cores": usable,
            "python": sys.version.split()[0], "host": platform.node(),
            "loadavg_at_start": [round(x, 2) for x in os.getloadavg()]}
