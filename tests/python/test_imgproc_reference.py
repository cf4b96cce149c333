"""The fast image operations against the reference build at the detection level.

uwar-core's image operations come in two builds (meson option imgproc): `fast`, uwar's own,
and `reference`, plain OpenCV calls. Here the same pipelines run on both builds' plugins (each
in its own process) on the shared photos and on uwscenesrc frames, and must report the same
markers: the same ids, each corner within TOL_PX of the reference build's. The reference build
is found at $UWAR_BUILD_REF (default ROOT/build-ref: meson setup build-ref -Dimgproc=reference),
the fast one at $UWAR_BUILD_FAST (default ROOT/build), whichever build runs the suite; without
both these tests skip and say so.
"""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.environ.get("UWAR_ROOT", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
FAST = os.environ.get("UWAR_BUILD_FAST", os.path.join(ROOT, "build"))
REF = os.environ.get("UWAR_BUILD_REF", os.path.join(ROOT, "build-ref"))
DATA = os.path.join(ROOT, "..", "shared", "data")
TOL_PX = 0.5

PHOTOS = [
    ("markers/opencv/singlemarkersoriginal.jpg", "DICT_6X6_250"),
    ("markers/opencv/img_00.jpg", "DICT_6X6_250"),
    ("markers/opencv/img_02.jpg", "DICT_6X6_250"),
    ("markers/opencv/img_03.jpg", "DICT_6X6_250"),
    ("markers/opencv/choriginal.jpg", "DICT_6X6_250"),
]
# Each enhancer that runs imgproc operations, before the detector.
CHAINS = {
    "uwaruco": "",
    "uwclahe": "uwclahe ! ",
    "uwbilateral": "uwbilateral ! ",
    "uwgaussian": "uwgaussian ! ",
    "uwfusion": "videoconvert ! uwfusion ! videoconvert ! ",
    "uwbcp": "videoconvert ! uwbcp ! videoconvert ! ",
}

RUNNER = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import uwmessages
out = []
for desc in json.loads(sys.stdin.read()):
    got = []
    uwmessages.run(desc, lambda name, m: got.append(m))
    out.append([[(k["id"], k["corners"]) for k in m["markers"]] for m in got])
print(json.dumps(out))
"""


def plugin_of(build):
    return os.path.join(build, "plugins", "libgstuwar.so")


def detections(build, descriptions):
    env = dict(os.environ, GST_PLUGIN_PATH=os.path.join(build, "plugins"),
               GST_REGISTRY=os.path.join(build, "registry-imgproc-compare.bin"))
    r = subprocess.run([sys.executable, "-c", RUNNER, os.path.join(ROOT, "pipelines")],
                       input=json.dumps(descriptions), capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


def needs_both_builds():
    if not os.path.exists(plugin_of(REF)):
        pytest.skip(f"no reference build at {REF} (meson setup {REF} -Dimgproc=reference && ninja -C {REF})")
    if not os.path.exists(plugin_of(FAST)):
        pytest.skip(f"no fast build at {FAST}")
    for build, want in ((FAST, "0"), (REF, "1")):
        with open(os.path.join(build, "lib", "uwar_imgproc_config.h")) as f:
            assert f"UWAR_IMGPROC_REFERENCE {want}" in f.read(), f"{build} is not the build it should be"


def compare(descriptions):
    fast, ref = detections(FAST, descriptions), detections(REF, descriptions)
    worst, markers = 0.0, 0
    for desc, f_frames, r_frames in zip(descriptions, fast, ref):
        assert len(f_frames) == len(r_frames), desc
        for i, (f, r) in enumerate(zip(f_frames, r_frames)):
            assert sorted(m[0] for m in f) == sorted(m[0] for m in r), f"{desc}: frame {i}"
            rd = {m[0]: m[1] for m in r}
            for mid, corners in f:
                for (fx, fy), (rx, ry) in zip(corners, rd[mid]):
                    worst = max(worst, abs(fx - rx), abs(fy - ry))
                markers += 1
    assert worst <= TOL_PX, f"corners differ by up to {worst:.3f} px"
    return markers, worst


@pytest.mark.parametrize("chain", sorted(CHAINS))
def test_fast_imgproc_finds_the_same_markers_as_reference_on_the_shared_photos(chain):
    needs_both_builds()
    if not os.path.isdir(DATA):
        pytest.skip(f"no shared test data at {DATA}")
    descs = []
    for path, dictionary in PHOTOS:
        descs.append(f"filesrc location={os.path.join(DATA, path)} ! jpegdec ! videoconvert ! "
                     f"imagefreeze num-buffers=1 ! {CHAINS[chain]}uwaruco dictionary={dictionary} "
                     f"post-messages=true ! fakesink")
    markers, worst = compare(descs)
    assert markers > 0 or chain != "uwaruco"
    print(f"{chain}: {markers} markers, corners within {worst:.4f} px")


@pytest.mark.parametrize("target", ["sheet", "baiae"])
def test_fast_imgproc_finds_the_same_markers_as_reference_on_uwscenesrc_frames(target):
    needs_both_builds()
    descs = [f"uwscenesrc target={target} num-buffers=20 path-duration=1 ! videoconvert ! {CHAINS[c]}uwaruco "
             f"post-messages=true ! fakesink" for c in ("uwaruco", "uwclahe", "uwbilateral")]
    markers, worst = compare(descs)
    assert markers > 0
    print(f"{target}: {markers} markers, corners within {worst:.4f} px")
