// Memory over frames (issue #20's watch item): the heap alive after 2N frames equals the heap
// alive after 3N frames, counted by the malloc replacement of tests/heapcount.c linked into
// this binary (every malloc, free, realloc, memalign of every library). A leak of one block
// per frame shows as N more allocations; allocator behaviour (glibc keeping freed memory,
// which RSS shows) does not move the count at all.
#include <cstdlib>
#include <string>
#include <vector>

#include <glib/gstdio.h>

#include "testutil.h"

extern "C" void uw_heap_live(long *allocations, long *bytes);

namespace {

// GLib 2.74's slice allocator hands out pieces of pages it keeps: a leaked GstBuffer or
// GList node would show only once a page fills. Every slice its own malloc, so each counts.
// OpenCV's parallel loops on the calling element's thread: TBB's workers join lazily under load
// and each brings its own per-thread state (seen: +29 allocations between frames 300 and 450 of
// arucodetect on a loaded machine, −2 on a rerun), which is OpenCV's pool, not per-frame growth.
// The plugin applies the variable when it loads (plugins/plugin.cpp); a value set by the caller wins.
__attribute__((constructor)) void every_slice_a_malloc() {
  setenv("G_SLICE", "always-malloc", 1);
  setenv("OPENCV_FOR_THREADS_NUM", "1", 0);
}

struct Live {
  long allocations = 0, bytes = 0;
};

struct Counter {
  guint64 frame = 0;
  guint64 at[3] = {0, 0, 0};
  Live live[3];
};

// In the sink's streaming thread before the sink sees the buffer: every element upstream
// has finished the frame, so the count is taken at the same point of every frame.
GstPadProbeReturn on_buffer(GstPad *, GstPadProbeInfo *, gpointer data) {
  auto *c = static_cast<Counter *>(data);
  ++c->frame;
  for (int i = 0; i < 3; ++i)
    if (c->frame == c->at[i]) uw_heap_live(&c->live[i].allocations, &c->live[i].bytes);
  return GST_PAD_PROBE_OK;
}

// Leaks one 100-byte block per frame: the test's own check that a leak is seen.
GstPadProbeReturn leak_a_block(GstPad *, GstPadProbeInfo *, gpointer) {
  static volatile void *sink;
  sink = g_malloc(100);
  (void) sink;
  return GST_PAD_PROBE_OK;
}

struct Growth {
  long allocations = 0, bytes = 0;  // from frame 2N to frame 3N
  guint64 frames = 0;
  std::string error;
};

bool have(const char *name) {
  GstElementFactory *f = gst_element_factory_find(name);
  if (f) gst_object_unref(f);
  return f != nullptr;
}

// Runs DESCRIPTION (its last element named "sink") for 3N frames, dropping every bus message
// but EOS and errors as it is posted; the live heap at frames N, 2N and 3N.
Growth grow(const std::string &description, guint64 n, bool leak = false) {
  Growth g;
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(description.c_str(), &err);
  if (err) {
    g.error = err->message;
    g_error_free(err);
    if (p) gst_object_unref(p);
    return g;
  }
  Counter counter;
  for (int i = 0; i < 3; ++i) counter.at[i] = n * (i + 1);
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  GstPad *pad = gst_element_get_static_pad(sink, "sink");
  gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER, on_buffer, &counter, nullptr);
  if (leak) gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER, leak_a_block, nullptr, nullptr);
  gst_object_unref(pad);
  gst_object_unref(sink);
  GstBus *bus = gst_element_get_bus(p);
  // Every message but EOS and errors is dropped where it is posted: the messages an
  // application has not popped yet are not the elements' heap. Popping them from this thread
  // left up to a window's worth alive at the probe when this thread was not scheduled (the
  // reference build's uwaruco: +466 allocations, ~3 per post-messages message, in 1 of 4 runs).
  gst_bus_set_sync_handler(
      bus,
      [](GstBus *, GstMessage *m, gpointer) {
        const GstMessageType t = GST_MESSAGE_TYPE(m);
        if (t == GST_MESSAGE_EOS || t == GST_MESSAGE_ERROR) return GST_BUS_PASS;
        gst_message_unref(m);  // a handler that drops a message owns it
        return GST_BUS_DROP;
      },
      nullptr, nullptr);
  gst_element_set_state(p, GST_STATE_PLAYING);
  for (;;) {
    GstMessage *m = gst_bus_timed_pop(bus, 300 * GST_SECOND);
    if (!m) {
      g.error = "no EOS within 300 s";
      break;
    }
    const bool eos = GST_MESSAGE_TYPE(m) == GST_MESSAGE_EOS;
    if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_ERROR) {
      GError *e = nullptr;
      gst_message_parse_error(m, &e, nullptr);
      g.error = e->message;
      g_error_free(e);
    }
    gst_message_unref(m);
    if (eos || !g.error.empty()) break;
  }
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  g.frames = counter.frame;
  g.allocations = counter.live[2].allocations - counter.live[1].allocations;
  g.bytes = counter.live[2].bytes - counter.live[1].bytes;
  return g;
}

// env2's approach in one second, then the camera holds still near the board while fish
// pass (markers lost behind them and found again, tracks end and begin) and noise and
// marine snow change every frame. A still camera: a moving one changes the size of the
// scratch that follows the content (the motion-blur box of uwscenesrc, uwtrack's patches,
// the detectors' candidate lists), which is no leak but moves the byte count.
std::string source(int width, int height, guint64 frames, const char *extra = "") {
  return "uwscenesrc environment=env2 path-duration=1 " + std::string(extra) + " num-buffers=" +
         std::to_string(frames) + " ! video/x-raw,width=" + std::to_string(width) +
         ",height=" + std::to_string(height) + " ! ";
}

struct Files {
  std::string dir;
  Files() {
    char tmpl[] = "/tmp/uwar-memory-XXXXXX";
    dir = g_mkdtemp(tmpl);
  }
  ~Files() {
    for (const char *f : {"frames.jsonl", "summary.json"}) g_remove((dir + "/" + f).c_str());
    g_rmdir(dir.c_str());
  }
  std::string countsink() const {
    return "uwcountsink name=sink location=" + dir + "/frames.jsonl summary-location=" + dir + "/summary.json";
  }
};

constexpr guint64 kN = 150;  // frames of warm-up; then the count at 2N and 3N

// At most one allocation per 30 frames and 32 bytes a frame between 2N and 3N; in practice
// the counts are equal or differ by a few (a thread's scratch, the clock).
void expect_flat(const Growth &g, const std::string &what) {
  ASSERT_TRUE(g.error.empty()) << what << ": " << g.error;
  ASSERT_EQ(g.frames, 3 * kN) << what;
  EXPECT_LE(g.allocations, long(kN / 30)) << what << ": " << g.allocations << " more allocations alive after "
                                          << 3 * kN << " frames than after " << 2 * kN;
  EXPECT_LE(g.bytes, long(32 * kN)) << what << ": " << g.bytes << " more bytes alive after " << 3 * kN
                                    << " frames than after " << 2 * kN;
  std::printf("  %s: %+ld allocations, %+ld bytes from frame %lu to %lu\n", what.c_str(), g.allocations,
              g.bytes, (unsigned long) (2 * kN), (unsigned long) (3 * kN));
}

}  // namespace

TEST(LiveHeap, TheCounterSeesEveryAllocationAndEveryFree) {
  Live a, b, c;
  uw_heap_live(&a.allocations, &a.bytes);
  std::vector<void *> blocks;
  blocks.reserve(100);
  uw_heap_live(&b.allocations, &b.bytes);
  for (int i = 0; i < 100; ++i) blocks.push_back(std::malloc(1000));
  uw_heap_live(&c.allocations, &c.bytes);
  EXPECT_EQ(c.allocations - b.allocations, 100);
  EXPECT_GE(c.bytes - b.bytes, 100 * 1000);
  for (void *&p : blocks) p = std::realloc(p, 3000);
  Live d;
  uw_heap_live(&d.allocations, &d.bytes);
  EXPECT_EQ(d.allocations, c.allocations);
  EXPECT_GE(d.bytes - b.bytes, 100 * 3000);
  for (void *p : blocks) std::free(p);
  blocks.clear();
  blocks.shrink_to_fit();
  Live e;
  uw_heap_live(&e.allocations, &e.bytes);
  EXPECT_EQ(e.allocations, a.allocations);
  EXPECT_EQ(e.bytes, a.bytes);
}

TEST(LiveHeap, AChainThatLeaksOneBlockAFrameIsCaught) {
  // The clean chain first: the process's one-time work (plugins loaded, threads started,
  // GStreamer's first caches) is done before the leaking run is counted.
  const std::string chain = "videotestsrc num-buffers=" + std::to_string(3 * kN) +
                            " ! video/x-raw,width=64,height=48 ! fakesink name=sink";
  Growth clean = grow(chain, kN);
  expect_flat(clean, "videotestsrc ! fakesink");
  Growth g = grow(chain, kN, true);
  ASSERT_TRUE(g.error.empty()) << g.error;
  EXPECT_GE(g.allocations, long(kN) - long(kN / 30)) << g.allocations << " allocations, " << g.bytes << " bytes";
  EXPECT_GE(g.bytes, long(100 * kN) - long(32 * kN)) << g.allocations << " allocations, " << g.bytes << " bytes";
}

// The chain of `./uwar stress longrun` (source, enhancer, detector, pose, overlay, sink).
TEST(LiveHeap, TheLongrunChainHoldsItsLiveHeapFlatOverFrames) {
  for (const char *e : {"uwscenesrc", "uwclahe", "uwaruco", "uwpose", "uwoverlay", "uwcountsink"})
    if (!have(e)) GTEST_SKIP() << e << " is not built";
  Files files;
  expect_flat(grow(source(320, 240, 3 * kN) + "uwclahe ! uwaruco ! uwpose calibration=from-truth ! uwoverlay ! " +
                       files.countsink(), kN),
              "longrun chain");
}

// The elements of session 5: uwauto choosing, uwtrack following with the board, uwpose
// solving the board, every message posted and popped.
TEST(LiveHeap, AutoTrackBoardPoseAndOverlayHoldTheirLiveHeapFlatOverFrames) {
  for (const char *e : {"uwscenesrc", "uwauto", "uwaruco", "uwtrack", "uwpose", "uwoverlay", "uwcountsink"})
    if (!have(e)) GTEST_SKIP() << e << " is not built";
  Files files;
  expect_flat(grow(source(320, 240, 3 * kN) +
                       "uwauto post-messages=true ! uwaruco board=baiae post-messages=true ! "
                       "uwtrack board=baiae post-messages=true ! "
                       "uwpose calibration=from-truth board=baiae post-messages=true ! uwoverlay show-truth=true ! " +
                       files.countsink(), kN),
              "auto/track/board chain");
}

TEST(LiveHeap, EveryDetectorHoldsItsLiveHeapFlatOverFrames) {
  struct D {
    const char *element, *scene;
  };
  for (const D &d : {D{"arucodetect", ""}, D{"aruco3detect", ""}, D{"uwaruco", ""},
                     D{"apriltagdetect", "dictionary=tag36h11"}}) {
    if (!have(d.element)) {
      std::printf("  %s is not built: skipped\n", d.element);
      continue;
    }
    expect_flat(grow(source(320, 240, 3 * kN, d.scene) + d.element + " post-messages=true ! fakesink name=sink", kN),
                d.element);
  }
}

TEST(LiveHeap, EveryEnhancerHoldsItsLiveHeapFlatOverFrames) {
  for (const char *e : {"uwgaussian", "uwmedian", "uwbilateral", "uwhisteq", "uwclahe", "uwdeblur", "uwwb",
                        "uwmbwb", "uwfusion", "uwbcp"}) {
    if (!have(e)) {
      std::printf("  %s is not built: skipped\n", e);
      continue;
    }
    expect_flat(grow(source(160, 120, 3 * kN) + "videoconvert ! video/x-raw,format=BGR ! " + e +
                         " ! uwaruco ! fakesink name=sink", kN),
                e);
  }
}
