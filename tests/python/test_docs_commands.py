"""Every shell command in README.md and docs/*.md code blocks runs (issue #14): documented
commands never rot.

The commands are taken from the fenced blocks (no language, sh, bash, shell, console):
each logical line (backslash continuations joined) that starts with ./uwar, gst-launch-1.0,
gst-inspect-1.0 or another program is one command. A command either runs here, with the
substitutions below, bounded in frames and time, and must exit 0 without an ERROR or
CRITICAL line; or it matches a SKIPPED rule that says why it cannot run in the suite.
A command that matches neither fails the test, so a new documented command is run or
explained, never silently ignored.

Substitutions (a user brings these; the suite makes small stand-ins):
  ./uwar launch ...         -> gst-launch-1.0 ... with the build's plugins (what ./uwar launch
                               execs after building; test_uwar_launch_wrapper runs the wrapper once)
  ./uwar demo               -> pipelines/demo.py --seconds 0.2 --out TMP (what ./uwar demo runs)
  location=dive.mp4         -> a 10-frame 640x360 H.264 MP4 of uwscenesrc's Baiae board, made once
  calibration=camera.yml    -> an OpenCV calibration YAML for that clip's camera
  v4l2src                   -> videotestsrc num-buffers=10 at 640x360 (there is no camera)
  autovideosink             -> fakesink (there is no display)
  num-buffers=N (N > 5)     -> num-buffers=5, and uwscenesrc renders 640x360
  relative output files     -> written in a temporary folder (the commands run there)
Each command gets 120 s.
"""
import glob
import os
import re
import shlex
import subprocess

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))
PY = "/usr/bin/python3"
TIMEOUT_S = 120

# (regular expression on the command, why it is not run by the suite)
SKIPPED = [
    (r"^\./uwar test\b", "the suite itself"),
    (r"^\./uwar score .*chapter\.toml", "the chapter's full grid takes hours (tests/python/test_uwbench.py runs uwbench on small inputs)"),
    (r"^\./uwar score .*quick\.toml", "the quick grid scores 4 environments x every enhancer x every detector, minutes on 2 cores "
                                      "(tests/python/test_uwbench.py runs the same code on small inputs)"),
    (r"^\./uwar score .*--scheduler", "needs a Dask cluster"),
    (r"^dask-(scheduler|worker)\b", "needs a Dask cluster"),
    (r"^(nice -n 19 )?\./uwar fuzz\b", "builds a clang libFuzzer tree and fuzzes for minutes (./uwar stress territory)"),
    (r"^build-fuzz/", "needs the fuzzing build of ./uwar fuzz"),
    (r"^/usr/bin/python3 tests/fuzz/fuzz_python\.py", "a 600 s fuzzing run"),
    (r"^tests/run-one fuzz_regressions", "the suite runs fuzz_regressions already"),
    (r"^cd /opt/uwar ", "a Dask worker on another machine"),
]

PROGRAMS = r"(\./uwar|gst-launch-1\.0|gst-inspect-1\.0|tests/|build-fuzz/|/usr/bin/python3|nice|dask-|cd )"


def documented_commands():
    """(file, command) for every shell command in the docs' code blocks."""
    out = []
    for path in [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md"))):
        text = open(path, encoding="utf-8").read()
        for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
            if m.group(1) not in ("", "sh", "bash", "shell", "console"):
                continue
            body = re.sub(r"\\\n\s*", " ", m.group(2))
            for line in body.splitlines():
                line = line.strip()
                if line.startswith("$ "):
                    line = line[2:]
                if re.match(PROGRAMS, line):
                    out.append((os.path.relpath(path, ROOT), line))
    return out


COMMANDS = documented_commands()


def skip_reason(cmd):
    for pattern, why in SKIPPED:
        if re.search(pattern, cmd):
            return why
    return None


def plugin_env():
    env = dict(os.environ)
    env["GST_PLUGIN_PATH"] = os.path.join(BUILD, "plugins") + (":" + env["GST_PLUGIN_PATH"] if env.get("GST_PLUGIN_PATH") else "")
    env.setdefault("GST_REGISTRY", os.path.join(BUILD, "registry.bin"))
    env["PYTHONPATH"] = os.path.join(ROOT, "pipelines") + (":" + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["UWAR_BUILD"] = BUILD
    return env


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """The stand-ins for what users bring: dive.mp4 and camera.yml."""
    d = tmp_path_factory.mktemp("docs-inputs")
    clip = d / "dive.mp4"
    subprocess.run(["gst-launch-1.0", "-q", "uwscenesrc", "num-buffers=10", "target=baiae", "path=approach",
                    "environment=env1", "!", "video/x-raw,width=640,height=360", "!", "videoconvert", "!",
                    "x264enc", "speed-preset=ultrafast", "!", "mp4mux", "!", "filesink", f"location={clip}"],
                   check=True, env=plugin_env(), timeout=TIMEOUT_S)
    calib = d / "camera.yml"
    # A 60-degree camera at 640x360, as OpenCV's calibrateCamera sample writes it.
    f = 320 / 0.57735
    calib.write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 360\n"
                     "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                     f"   data: [ {f:.3f}, 0., 319.5, 0., {f:.3f}, 179.5, 0., 0., 1. ]\n"
                     "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                     "   data: [ 0., 0., 0., 0., 0. ]\n")
    return {"clip": str(clip), "calibration": str(calib)}


def substitute(cmd, inputs, tmp):
    """The argv that runs `cmd` here (see the module docstring), and the substitutions made."""
    made = []
    if cmd.startswith("./uwar demo"):
        return [PY, os.path.join(ROOT, "pipelines", "demo.py"), "--seconds", "0.2", "--out", str(tmp)], ["demo: 0.2 s"]
    argv = shlex.split(cmd, comments=True)
    if argv[:2] == ["./uwar", "launch"]:
        argv = ["gst-launch-1.0"] + argv[2:]
        made.append("./uwar launch -> gst-launch-1.0")
    elif argv[:2] == ["./uwar", "inspect"]:
        argv = ["gst-inspect-1.0"] + argv[2:]
    out = []
    for a in argv:
        if a == "location=dive.mp4":
            a = "location=" + inputs["clip"]
            made.append("dive.mp4")
        elif a == "calibration=camera.yml":
            a = "calibration=" + inputs["calibration"]
            made.append("camera.yml")
        elif a == "autovideosink":
            a = "fakesink"
            made.append("autovideosink -> fakesink")
        elif a == "v4l2src":
            out += ["videotestsrc", "num-buffers=10", "!", "video/x-raw,width=640,height=360"]
            made.append("v4l2src -> videotestsrc")
            continue
        elif re.fullmatch(r"num-buffers=\d+", a) and int(a.split("=")[1]) > 5:
            a = "num-buffers=5"
            made.append("num-buffers=5")
        out.append(a)
        if a == "uwscenesrc" or (out[-1].startswith("uwscenesrc") and len(out) == 2):
            pass
    # uwscenesrc renders small: caps right after its properties.
    if "uwscenesrc" in out:
        i = out.index("uwscenesrc") + 1
        while i < len(out) and out[i] != "!":
            i += 1
        if i < len(out) and not out[i + 1].startswith("video/x-raw"):
            out[i + 1:i + 1] = ["video/x-raw,width=640,height=360", "!"]
            made.append("uwscenesrc at 640x360")
    return out, made


def test_every_documented_command_is_run_or_explained():
    assert len(COMMANDS) >= 20, COMMANDS  # the docs do document commands
    unexplained = [(f, c) for f, c in COMMANDS
                   if skip_reason(c) is None and not re.match(r"^(\./uwar (launch|demo|inspect)|gst-launch-1\.0|gst-inspect-1\.0)\b", c)]
    assert not unexplained, "documented commands neither run by this test nor in SKIPPED: %r" % unexplained


RUNNABLE = [(f, c) for f, c in COMMANDS if skip_reason(c) is None]


@pytest.mark.parametrize("where,cmd", RUNNABLE, ids=[f"{f}:{c[:60]}" for f, c in RUNNABLE])
def test_documented_command_runs(where, cmd, inputs, tmp_path):
    argv, made = substitute(cmd, inputs, tmp_path)
    try:
        r = subprocess.run(argv, cwd=tmp_path, env=plugin_env(), capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{where}: `{cmd}` ran over {TIMEOUT_S} s (substitutions: {made})")
    log = r.stdout + r.stderr
    bad = [line for line in log.splitlines() if re.match(r"^(ERROR|.*CRITICAL)", line)]
    assert r.returncode == 0 and not bad, (
        f"{where}: `{cmd}` failed (exit {r.returncode}; substitutions: {made})\n{' '.join(argv)}\n{log[-3000:]}")


def test_uwar_launch_wrapper_runs_a_pipeline(tmp_path):
    """./uwar launch itself (it builds first: a no-op on a built tree)."""
    r = subprocess.run([os.path.join(ROOT, "uwar"), "launch", "-q", "uwscenesrc", "num-buffers=2", "!",
                        "video/x-raw,width=320,height=240", "!", "uwaruco", "!", "fakesink"],
                       cwd=tmp_path, env=dict(os.environ, UWAR_BUILD=BUILD), capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
