// State and concurrency: every element survives a thousand state cycles with no stale
// state, and property changes from another thread while PLAYING.
#include <algorithm>
#include <atomic>
#include <thread>

#include <gst/app/gstappsink.h>
#include <gst/video/video.h>

#include "testutil.h"
#include "uwar/uwarmeta.h"

namespace {

struct Case {
  const char *element;   // factory name
  const char *props;     // extra launch properties
  const char *thrash;    // property set from another thread (int or double)
  double lo, hi;
};

// Every element that takes and gives raw video; missing ones are skipped (reported).
const Case kCases[] = {
    {"arucodetect", "", "adaptive-thresh-constant", 3, 12},
    {"aruco3detect", "", "min-marker-length-ratio", 0.0, 0.2},
    {"uwaruco", "", "threshold-constant", 2, 9},
    {"apriltagdetect", "", "quad-decimate", 1, 3},
    {"uwgaussian", "", "sigma", 0.0, 2.0},
    {"uwmedian", "", nullptr, 0, 0},  // window must be odd: no range of values to sweep,
    {"uwbilateral", "", "sigma-color", 1, 8},
    {"uwhisteq", "", nullptr, 0, 0},
    {"uwclahe", "", "clip-limit", 1, 6},
    {"uwdeblur", "", "weight", 0, 4},
    {"uwwb", "", "black-percentile", 0, 5},
    {"uwmbwb", "", "white-percentile", 95, 100},
    {"uwfusion", "", "exposedness-sigma", 0.1, 0.5},
    {"uwbcp", "", "t-min", 0.05, 0.5},
    {"uwpose", "approximate-fov=60", "marker-length", 0.05, 0.3},
    {"uwoverlay", "", "axis-length", 0.05, 0.5},
};

bool have(const char *name) {
  GstElementFactory *f = gst_element_factory_find(name);
  if (f) gst_object_unref(f);
  return f != nullptr;
}

std::string pipeline_for(const Case &c) {
  return std::string("videotestsrc pattern=ball is-live=false ! video/x-raw,format=I420,width=320,height=240,framerate=30/1 ! ") +
         c.element + " name=el " + c.props + " ! appsink name=sink sync=false max-buffers=1 drop=false";
}

GstBuffer *pull(GstElement *sink) {
  // Sanitizer and valgrind runs are 10-50x slower: UW_TIMEOUT_SCALE stretches the wait.
  static const double scale = std::max(1.0, g_ascii_strtod(g_getenv("UW_TIMEOUT_SCALE") ? g_getenv("UW_TIMEOUT_SCALE") : "1", nullptr));
  GstSample *s = gst_app_sink_try_pull_sample(GST_APP_SINK(sink), (GstClockTime) (5 * GST_SECOND * scale));
  if (!s) return nullptr;
  GstBuffer *b = gst_buffer_ref(gst_sample_get_buffer(s));
  gst_sample_unref(s);
  return b;
}

}  // namespace

class EveryElement : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override {
    if (!have(GetParam().element)) GTEST_SKIP() << GetParam().element << " is not built";
  }
};

// PLAYING -> PAUSED -> READY -> NULL and back, 1000 times: no crash, and the stream
// restarts from scratch every time (a detector's first frame index is 0 again).
TEST_P(EveryElement, ThousandStateCycles) {
  const Case &c = GetParam();
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(pipeline_for(c).c_str(), &err);
  ASSERT_EQ(err, nullptr);
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  const GstState cycle[] = {GST_STATE_PLAYING, GST_STATE_PAUSED, GST_STATE_READY, GST_STATE_NULL};
  for (int i = 0; i < 1000; ++i) {
    for (GstState s : cycle) {
      ASSERT_NE(gst_element_set_state(p, s), GST_STATE_CHANGE_FAILURE) << "cycle " << i;
      if (s == GST_STATE_PLAYING && i % 100 == 0) {
        // Every hundredth cycle: let frames flow and check the state is fresh.
        GstBuffer *b = pull(sink);
        ASSERT_NE(b, nullptr) << c.element << " produced nothing in cycle " << i;
        // The first buffer after a restart (appsink keeps it: max-buffers=1, no drop) must be
        // frame 0 again: no frame-to-frame state survives a stop.
        if (UwMarkerMeta *m = uw_buffer_get_marker_meta(b, nullptr)) {
          EXPECT_EQ(m->frame, 0u) << "cycle " << i;
        }
        gst_buffer_unref(b);
      }
    }
  }
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
  EXPECT_EQ(msg, nullptr) << c.element << " posted an error while cycling";
  if (msg) gst_message_unref(msg);
  gst_object_unref(bus);
  gst_object_unref(sink);
  gst_object_unref(p);
}

// Properties changed from another thread many times a second while PLAYING: the
// element keeps producing frames and posts no error. (Run under ThreadSanitizer by
// ./uwar stress tsan.)
TEST_P(EveryElement, PropertiesChangedWhilePlaying) {
  const Case &c = GetParam();
  if (!c.thrash) GTEST_SKIP() << c.element << ": no property to change";
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(pipeline_for(c).c_str(), &err);
  ASSERT_EQ(err, nullptr);
  GstElement *el = gst_bin_get_by_name(GST_BIN(p), "el");
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  GParamSpec *spec = g_object_class_find_property(G_OBJECT_GET_CLASS(el), c.thrash);
  ASSERT_NE(spec, nullptr) << c.element << " has no property " << c.thrash;
  ASSERT_NE(gst_element_set_state(p, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE);
  std::atomic<bool> stop{false};
  std::atomic<int> sets{0};
  std::thread writer([&] {
    for (int i = 0; !stop; ++i) {
      const double v = c.lo + (c.hi - c.lo) * ((i * 37) % 101) / 100.0;
      if (G_IS_PARAM_SPEC_INT(spec)) g_object_set(el, c.thrash, (int) v, NULL);
      else if (G_IS_PARAM_SPEC_FLOAT(spec)) g_object_set(el, c.thrash, (float) v, NULL);
      else g_object_set(el, c.thrash, v, NULL);
      ++sets;
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  });
  // Until the writer has changed the property 200 times (and at least 60 frames).
  int frames = 0;
  bool stalled = false;
  while (frames < 60 || sets < 200) {
    GstBuffer *b = pull(sink);
    if (!b) {
      stalled = true;
      break;
    }
    gst_buffer_unref(b);
    ++frames;
  }
  stop = true;
  writer.join();
  EXPECT_FALSE(stalled) << c.element << " stalled after " << frames << " frames";
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
  if (msg) {
    GError *e = nullptr;
    gst_message_parse_error(msg, &e, nullptr);
    ADD_FAILURE() << c.element << ": " << e->message;
    g_error_free(e);
    gst_message_unref(msg);
  }
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(el);
  gst_object_unref(sink);
  gst_object_unref(p);
}

INSTANTIATE_TEST_SUITE_P(Stress, EveryElement, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<Case> &i) { return std::string(i.param.element); });
