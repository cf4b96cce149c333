"""uwbench's cost cuts, each checked against what it must not change: the runs of one input in
one gst-launch process (the input decoded once, one tee, one chain feeding several detectors
when its frames do not depend on them) give the results the runs give alone, and a run that
fails in its group fails alone; OPENCV_FOR_THREADS_NUM=1 keeps OpenCV on the element's thread
(the timing meta's thread-CPU clock then counts its work); every run's CPU time is recorded.
Runs under /usr/bin/python3 with PYTHONPATH=pipelines (./uwar test)."""
import dataclasses
import glob
import os
import re
import subprocess

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
BUILD = os.environ.get("UWAR_BUILD", os.path.join(ROOT, "build"))

from uwbench import experiment, runner, scenes
from uwbench.spec import RunSpec

ENV = dict(os.environ, GST_PLUGIN_PATH=os.path.join(BUILD, "plugins"),
           GST_REGISTRY=os.path.join(BUILD, "registry-test-uwbench.bin"),
           PYTHONPATH=os.path.join(ROOT, "pipelines"), UWAR_BUILD=BUILD)


def have(*elements):
    return all(subprocess.run(["gst-inspect-1.0", e], env=ENV, capture_output=True).returncode == 0 for e in elements)


needs_elements = pytest.mark.skipif(not have("uwscenesrc", "uwcountsink", "arucodetect", "apriltagdetect", "uwclahe",
                                             "uwmbwb", "uwwb"), reason="the uwar plugin is not built")

TOML = """
[experiment]
name = "groups"
[inputs]
env1 = "synth:env1?seconds=1"
env2 = "synth:env2?seconds=1"
[enhancers]
original = "none"
clahe2 = "clahe clip-limit=2"
mbwb = "mbwb black-percentile=3 white-percentile=97"
[detectors]
aruco = "arucodetect"
apriltag = "apriltagdetect"
"""


def specs_of(tmp_path, text=TOML, **common):
    p = tmp_path / "e.toml"
    p.write_text(text)
    return experiment.run_specs(experiment.load(str(p)), "build", **common)


# ---------------------------------------------------------------- planning, without running

def test_runs_are_grouped_by_input_and_never_beyond_the_group_size(tmp_path):
    specs = specs_of(tmp_path)
    for size in (1, 2, 3, 5, 8):
        groups = runner.plan_groups(specs, size)
        assert sorted(s.key for g in groups for s in g) == sorted(s.key for s in specs)  # each run once
        for g in groups:
            assert 1 <= len(g) <= size and len({s.input for s in g}) == 1
    assert [len(g) for g in runner.plan_groups(specs, 8)] == [6, 6]
    # a shareable chain's detectors stay together when they fit
    for g in runner.plan_groups(specs, 3):
        chains = [runner.split_middle(s)[0] for s in g if s.shares_chain]
        assert all(chains.count(c) == 2 for c in chains)


def test_timing_runs_are_never_grouped(tmp_path):
    specs = specs_of(tmp_path, timing=True)
    assert all(len(g) == 1 for g in runner.plan_groups(specs, 8))


def test_a_chain_feeds_several_detectors_only_when_its_frames_do_not_depend_on_them(tmp_path):
    specs = [s for s in specs_of(tmp_path) if s.input == "env1"]
    by = {(s.enhancer, s.detector): s for s in specs}
    assert by["clahe2", "aruco"].shares_chain and by["original", "aruco"].shares_chain
    assert not by["mbwb", "aruco"].shares_chain  # uwmbwb steers by the detector's quads
    desc, paths = runner.group_launch(specs, "videotestsrc num-buffers=1", str(tmp_path))
    assert desc.count("uwclahe ") == 1 and desc.count("uwmbwb ") == 2  # one clahe for two detectors
    assert desc.count("tee name=") == 3                                # the source's, clahe's, the original's
    assert desc.count("uwcountsink ") == len(specs) == len(set(paths))
    names = re.findall(r"name=(\S+)", desc)
    assert len(names) == len(set(names))                              # every element's name is unique
    # each run's own middle is in the group: its chain, then its detector
    for n, s in enumerate(specs):
        chain, det = runner.split_middle(s)
        assert f"{det.replace('name=det', f'name=b{n}_det')} ! uwcountsink name=b{n}_sink" in desc
    assert runner.split_middle(dataclasses.replace(by["clahe2", "aruco"], chain="", detect="")) == \
        runner.split_middle(by["clahe2", "aruco"])


def test_the_feedback_list_names_every_element_that_reads_the_detectors_event():
    readers = {os.path.basename(p)[:-4] for p in glob.glob(os.path.join(ROOT, "plugins", "*.cpp"))
               if "uw_marker_quads_event_parse" in open(p, encoding="utf-8").read()}
    assert readers, "no element reads the uw-marker-quads event: the check looks in the wrong place"
    assert readers <= set(experiment.FEEDBACK_ELEMENTS), f"add {readers - set(experiment.FEEDBACK_ELEMENTS)}"


def test_the_run_environment_is_part_of_the_key(tmp_path):
    a = specs_of(tmp_path, env={"GLIBC_TUNABLES": runner.MALLOC_TUNABLES})
    b = specs_of(tmp_path, env={})
    assert not {s.key for s in a} & {s.key for s in b}


def test_env2_stays_mpeg2_in_a_transport_stream():
    fps, seconds, outputs = scenes.ENVS["env2"]
    suffix, encode, w, h = outputs[0]
    assert suffix == "ts" and encode.startswith("mpeg2enc ") and encode.endswith("mpegtsmux")


# ---------------------------------------------------------------- real runs

def raw_specs(tmp_path, enhancers, detectors, frames=8):
    """Runs on uwscenesrc's raw frames (deterministic), small, with its truth in the buffers."""
    source = (f"uwscenesrc environment=env1 num-buffers={frames} path-duration=1 ! "
              f"video/x-raw,format=I420,width=640,height=360,framerate=30/1")
    text = ("[experiment]\nname = \"raw\"\n[inputs]\nx = \"synth:env1?seconds=1\"\n[enhancers]\n"
            + "".join(f"{k} = \"{v}\"\n" for k, v in enhancers.items()) + "[detectors]\n"
            + "".join(f"{k} = \"{v}\"\n" for k, v in detectors.items()))
    specs = specs_of(tmp_path, text, plugin_path=os.path.join(BUILD, "plugins"),
                     registry=os.path.join(BUILD, "registry-test-uwbench.bin"),
                     env={"UWAR_TIMING_CLOCK": "thread-cpu", "OPENCV_FOR_THREADS_NUM": "1"})
    return [dataclasses.replace(s, synth=None, source_launch=source, expected_frames=frames) for s in specs]


def essentials(r):
    return [(f["frame"], f["markers"], sorted(f["times_us"])) for f in r["frames"]]


@needs_elements
def test_a_group_gives_every_run_the_results_it_gets_alone(tmp_path):
    specs = raw_specs(tmp_path, {"original": "none", "clahe2": "clahe clip-limit=2",
                                 "mbwb": "mbwb black-percentile=3 white-percentile=97"},
                      {"aruco": "arucodetect", "apriltag": "apriltagdetect"})
    grouped = runner.run_group(specs)
    assert [r["key"] for r in grouped] == [s.key for s in specs]
    for s, r in zip(specs, grouped):
        alone = runner.run_one(s)
        assert r["ok"] and alone["ok"], (r.get("error"), alone.get("error"))
        assert "after_group" not in r and r["group"]["runs"] == len(specs)
        assert "tee name=src" in r["group_launch"] and f"b{specs.index(s)}_det" in r["group_launch"]
        assert r["launch"].replace(r["launch"].split("uwcountsink")[1], "") == \
            alone["launch"].replace(alone["launch"].split("uwcountsink")[1], "")  # its own pipeline, as alone
        assert essentials(r) == essentials(alone)          # markers frame by frame; times named enh0.., det
        assert r["summary"]["markers_found"] == alone["summary"]["markers_found"]
        assert set(r["summary"]["mean_ms"]) == set(alone["summary"]["mean_ms"])
        assert alone["cpu_seconds"] > 0 and r["group"]["cpu_seconds"] > 0


@needs_elements
def test_a_run_that_fails_in_its_group_fails_alone_and_the_others_are_done(tmp_path):
    specs = raw_specs(tmp_path, {"original": "none", "bad": "wb black-percentile=60 white-percentile=40"},
                      {"aruco": "arucodetect", "apriltag": "apriltagdetect"})
    results = {(r["enhancer"], r["detector"]): r for r in runner.run_group(specs)}
    assert len(results) == 4
    for det in ("aruco", "apriltag"):
        good, bad = results["original", det], results["bad", det]
        assert good["ok"] and good["after_group"]            # done alone, after the group failed
        assert "group_launch" not in good and "group" not in good
        assert not bad["ok"] and "group" not in bad          # its own failure, from its own run
        assert "percentile" in bad["error"].lower(), bad["error"]


@needs_elements
def test_a_group_that_loses_frames_is_not_done(tmp_path):
    specs = [dataclasses.replace(s, expected_frames=9)  # the source gives 8
             for s in raw_specs(tmp_path, {"original": "none"}, {"aruco": "arucodetect", "apriltag": "apriltagdetect"})]
    for r in runner.run_group(specs):
        assert not r["ok"] and "incomplete: 8 of 9" in r["error"]


@needs_elements
def test_opencv_for_threads_num_keeps_opencv_on_the_elements_thread():
    code = ("import gi; gi.require_version('Gst', '1.0'); from gi.repository import Gst; Gst.init(None); "
            "import cv2; before = cv2.getNumThreads(); Gst.ElementFactory.make('arucodetect'); "
            "print(before, cv2.getNumThreads(), cv2.__file__)")

    def threads(**env):
        out = subprocess.run(["/usr/bin/python3", "-c", code], env={**ENV, **env}, capture_output=True, text=True)
        if out.returncode != 0:
            pytest.skip(f"no OpenCV for /usr/bin/python3: {out.stderr[-300:]}")
        before, after, where = out.stdout.split()
        if not where.startswith("/usr/lib"):
            pytest.skip(f"cv2 at {where} is not the system OpenCV the plugin links")
        return int(before), int(after)
    assert threads(OPENCV_FOR_THREADS_NUM="1")[1] == 1
    before, after = threads(OPENCV_FOR_THREADS_NUM="")
    assert after == before  # empty: OpenCV's own default
