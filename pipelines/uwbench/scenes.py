"""The chapter's four sites as uwscenesrc renders them, each in the file type it was recorded
in (Table 2); `./uwar synth` (pipelines/synth.py) and the scorer's render cache both write them
from here, so a scored synthetic input is the file `./uwar synth` writes.

  env1  MPEG-4 part 2 in MP4, 1920x1080, 29.97 fps, 31 s
  env2  MPEG-2 in an MPEG transport stream, 1920x1080, 30 fps, 85 s
  env3  MPEG-4 part 2 in MP4, 1920x1440, 24 fps, 160 s
  env4  MPEG-4 part 2 in MP4 at 1920x1080 and raw YUV (y4m) at 1280x720, 30 fps, 81 s

`python3 -m uwbench.scenes RENDER.json` renders one video (used by the render cache).
"""
import json
import os
import shlex
import subprocess
import sys

# avenc_mpeg4's output re-timed in Python on its way to mp4mux (see run_retimed).
MP4 = ("avenc_mpeg4 bitrate=12000000 max-bframes=0 ! appsink name=es sync=false appsrc name=mux format=time ! "
       "video/mpeg,mpegversion=4,systemstream=false ! mp4mux")

# name -> fps (num, den), seconds, [(suffix, encoder+muxer, width, height)]
ENVS = {
    "env1": ((30000, 1001), 31.0, [("mp4", MP4, 1920, 1080)]),
    # mpegpsmux loses the last GOPs of mpeg2enc's output (39 of 60 frames); mpegtsmux keeps them all.
    # disable-encode-retries: no second pass per picture for the bit rate, 0.27 instead of 0.48 s CPU
    # a 1080p frame, about the same size (1.44 MB for 3 s); avenc_mpeg2video cannot replace it
    # (gst-libav 1.22.0 gives FFmpeg the time base 1/1000000000: "MPEG-1/2 does not support
    # 1000000000/1 fps" whatever the caps' frame rate).
    "env2": ((30, 1), 85.0, [("ts", "mpeg2enc format=3 constraints=false disable-encode-retries=true ! "
                                    "mpegvideoparse ! mpegtsmux", 1920, 1080)]),
    "env3": ((24, 1), 160.0, [("mp4", MP4, 1920, 1440)]),
    "env4": ((30, 1), 81.0, [("mp4", MP4, 1920, 1080),
                             ("y4m", "y4menc", 1280, 720)]),
}


def frames_of(fps, seconds):
    return max(1, int(round(seconds * fps[0] / fps[1])))


def pipeline(env, fps, frames, path_seconds, encode, width, height, video, truth, seed=None, props=()):
    """gst-launch description rendering one video and its truth. path-duration keeps the
    chapter's camera path when the video is shortened: the approach covers the whole way
    in the shorter time. props: further (uwscenesrc property, value) pairs."""
    extra = "".join(f" {k}={shlex.quote(str(v))}" for k, v in props)
    seed_text = f" seed={seed}" if seed is not None else ""
    return (f"uwscenesrc environment={env} num-buffers={frames}{seed_text} "
            f"path-duration={path_seconds}{extra} truth-location={shlex.quote(truth)} ! "
            f"video/x-raw,format=I420,width={width},height={height},framerate={fps[0]}/{fps[1]} ! "
            f"queue max-size-buffers=4 max-size-bytes=0 max-size-time=0 ! "  # encode while the next frame renders
            f"{encode} ! filesink location={shlex.quote(video)}")


def run_retimed(desc, fps):
    """Runs desc, which has '... avenc_mpeg4 ! appsink name=es' and 'appsrc name=mux ! mp4mux ...':
    Debian 12's avenc_mpeg4 (gst-libav 1.22.0 with FFmpeg 5.1) drops every timestamp, and
    mp4mux refuses buffers without one. The frames come out in order and one per input
    frame (no B-frames), so their times are put back from the frame index and rate."""
    import gi
    gi.require_version("Gst", "1.0")
    from gi.repository import Gst
    Gst.init(None)
    p = Gst.parse_launch(desc)
    es, mux = p.get_by_name("es"), p.get_by_name("mux")
    # The muxer's branch prerolls only on what we push, which waits on appsink: don't let
    # the file sink hold the pipeline in PAUSED for it.
    it = p.iterate_sinks()
    while True:
        ok, sink = it.next()
        if ok != Gst.IteratorResult.OK:
            break
        if sink is not es:
            sink.set_property("async", False)
    # Stopped in every case: a Ctrl-C between two samples left the pipeline's threads
    # rendering into a full appsink and the interpreter's exit waiting on them.
    try:
        p.set_state(Gst.State.PLAYING)
        n = 0
        while True:
            sample = es.emit("pull-sample")
            if sample is None:
                break
            if n == 0:
                mux.set_property("caps", sample.get_caps())
            buf = sample.get_buffer().copy()  # a new buffer (same memory) that we may stamp
            buf.pts = buf.dts = Gst.util_uint64_scale(n, fps[1] * Gst.SECOND, fps[0])
            buf.duration = Gst.util_uint64_scale(n + 1, fps[1] * Gst.SECOND, fps[0]) - buf.pts
            if mux.emit("push-buffer", buf) != Gst.FlowReturn.OK:
                break
            n += 1
        mux.emit("end-of-stream")
        msg = p.get_bus().timed_pop_filtered(Gst.CLOCK_TIME_NONE, Gst.MessageType.EOS | Gst.MessageType.ERROR)
        rc = 0
        if msg.type == Gst.MessageType.ERROR:
            err, dbg = msg.parse_error()
            print(f"synth: {err.message} ({dbg})", file=sys.stderr)
            rc = 1
    finally:
        p.set_state(Gst.State.NULL)
    return rc


def render(desc, fps):
    """Runs one rendering description; returns gst-launch's (or run_retimed's) exit code."""
    if "appsrc name=mux" in desc:
        return run_retimed(desc, fps)
    # Dies with this process (a stopped or timed-out scorer kills it): no orphan writes on
    # into the cache's .part files.
    def die_with_parent():
        try:
            import ctypes
            import signal
            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass
    return subprocess.run(["gst-launch-1.0", "-q", "-e"] + shlex.split(desc), preexec_fn=die_with_parent).returncode


if __name__ == "__main__":
    # python3 -m uwbench.scenes JOB.json: {"pipeline": ..., "fps": [n, d]} (the render cache)
    import resource
    with open(sys.argv[1]) as f:
        job = json.load(f)
    rc = render(job["pipeline"], tuple(job["fps"]))
    if job.get("cpu_out"):  # this process's and its children's CPU seconds, for the report
        self_, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        with open(job["cpu_out"], "w") as f:
            json.dump(self_.ru_utime + self_.ru_stime + kids.ru_utime + kids.ru_stime, f)
    sys.exit(rc)
