// The eight enhancers of issue 3 part A, through the real elements in real pipelines:
// each against an independent computation (OpenCV's own filters on the same Y plane, a
// hand-computed percentile stretch, the unsharp formula on a step edge), chroma and
// memory left alone, every format at an odd width, live property changes, passthrough,
// metas, MBUWWB's feedback from a detector, and the marker gain on degraded real photos.
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <numeric>

#include <gst/app/gstappsink.h>
#include <gst/app/gstappsrc.h>
#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/enhance/filters.hpp"
#include "uwar/error.hpp"
#include "uwar/imgproc/backend.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/imgproc/yuv420.hpp"
#include "uwar/marker.hpp"
#include "uwar/uwarmeta.h"

using namespace uwtest;

namespace {

const int kW = 641, kH = 481;  // odd on purpose: padded strides, odd chroma sizes

// A textured BGR test image: gradients, shapes, and seeded noise.
cv::Mat test_image(int w = kW, int h = kH) {
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(40 + 120 * x / w, 60 + 100 * y / h, 90 + (x * y) % 60);
  cv::rectangle(img, cv::Rect(w / 5, h / 4, w / 4, h / 3), cv::Scalar(20, 30, 200), cv::FILLED);
  cv::circle(img, cv::Point(2 * w / 3, h / 2), h / 5, cv::Scalar(230, 220, 40), cv::FILLED);
  cv::Mat out, noise(h, w, CV_16SC3);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::NORMAL, 0, 12);
  img.convertTo(out, CV_16SC3);
  out += noise;
  out.convertTo(img, CV_8UC3);  // saturates
  return img;
}

// A copy of plane `plane` of a buffer holding a FORMAT frame of w x h.
cv::Mat plane_of(GstBuffer *buf, const std::string &format, int w, int h, int plane) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, gst_video_format_from_string(format.c_str()), w, h);
  GstVideoFrame frame;
  EXPECT_TRUE(gst_video_frame_map(&frame, &info, buf, GST_MAP_READ));
  const GstVideoFormatInfo *f = info.finfo;
  int pw = GST_VIDEO_FRAME_COMP_WIDTH(&frame, plane), ph = GST_VIDEO_FRAME_COMP_HEIGHT(&frame, plane);
  int ch = GST_VIDEO_FORMAT_INFO_PSTRIDE(f, plane);
  if (GST_VIDEO_FORMAT_INFO_N_PLANES(f) == 1) {
    pw = w;
    ph = h;
  }
  cv::Mat view(ph, pw, CV_8UC(ch), GST_VIDEO_FRAME_PLANE_DATA(&frame, plane),
               GST_VIDEO_FRAME_PLANE_STRIDE(&frame, plane));
  cv::Mat copy = view.clone();
  gst_video_frame_unmap(&frame);
  return copy;
}

int n_planes(const std::string &format) {
  return GST_VIDEO_FORMAT_INFO_N_PLANES(gst_video_format_get_info(gst_video_format_from_string(format.c_str())));
}

double max_abs_diff(const cv::Mat &a, const cv::Mat &b) {
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.type(), b.type());
  if (a.size() != b.size() || a.type() != b.type()) return 1e9;
  return cv::norm(a, b, cv::NORM_INF);
}

// The Y plane of `image` in `format` as videoconvert makes it, and the element's output.
struct YRun {
  cv::Mat in_y, out_y;
  std::string error;
};
YRun run_y(const cv::Mat &bgr, const std::string &format, const std::string &element) {
  YRun r;
  RunResult a = run_on_image(bgr, format, "");
  RunResult b = run_on_image(bgr, format, element);
  r.error = a.error + b.error;
  if (a.buffers.size() != 1 || b.buffers.size() != 1) {
    r.error += " (no buffer)";
    return r;
  }
  r.in_y = plane_of(a.buffers[0], format, bgr.cols, bgr.rows, 0);
  r.out_y = plane_of(b.buffers[0], format, bgr.cols, bgr.rows, 0);
  return r;
}

// ---------------------------------------------------------- a small pipeline runner
// appsrc ! <middle> ! appsink, with the buffers made here (so metas can be attached) and
// a hook that runs in the streaming thread before each buffer enters element "e".
struct Runner {
  GstElement *pipeline = nullptr, *src = nullptr, *sink = nullptr, *e = nullptr;
  std::vector<GstBuffer *> out;
  std::string error;

  Runner(const std::string &middle, const std::string &caps) {
    GError *err = nullptr;
    pipeline = gst_parse_launch(("appsrc name=src format=time block=true caps=\"" + caps + "\" ! " +
                                 middle + " ! appsink name=sink sync=false").c_str(), &err);
    if (err) {
      error = err->message;
      g_error_free(err);
      return;
    }
    src = gst_bin_get_by_name(GST_BIN(pipeline), "src");
    sink = gst_bin_get_by_name(GST_BIN(pipeline), "sink");
    e = gst_bin_get_by_name(GST_BIN(pipeline), "e");
    GstAppSinkCallbacks cb = {};
    cb.new_sample = [](GstAppSink *s, gpointer d) -> GstFlowReturn {
      GstSample *sample = gst_app_sink_pull_sample(s);
      static_cast<Runner *>(d)->out.push_back(gst_buffer_ref(gst_sample_get_buffer(sample)));
      gst_sample_unref(sample);
      return GST_FLOW_OK;
    };
    gst_app_sink_set_callbacks(GST_APP_SINK(sink), &cb, this, nullptr);
    gst_element_set_state(pipeline, GST_STATE_PLAYING);
  }
  ~Runner() {
    if (pipeline) gst_element_set_state(pipeline, GST_STATE_NULL);
    for (GstBuffer *b : out) gst_buffer_unref(b);
    if (src) gst_object_unref(src);
    if (sink) gst_object_unref(sink);
    if (e) gst_object_unref(e);
    if (pipeline) gst_object_unref(pipeline);
  }
  static GstBuffer *buffer_of(const cv::Mat &m, int index) {
    const size_t row = m.cols * m.elemSize(), stride = (row + 3) & ~size_t(3);
    GstBuffer *buf = gst_buffer_new_allocate(nullptr, stride * m.rows, nullptr);
    GstMapInfo map;
    gst_buffer_map(buf, &map, GST_MAP_WRITE);
    for (int y = 0; y < m.rows; ++y) memcpy(map.data + y * stride, m.ptr(y), row);
    gst_buffer_unmap(buf, &map);
    GST_BUFFER_PTS(buf) = index * GST_SECOND / 30;
    GST_BUFFER_DURATION(buf) = GST_SECOND / 30;
    return buf;
  }
  void push(GstBuffer *buf) { gst_app_src_push_buffer(GST_APP_SRC(src), buf); }
  // Sends EOS and waits for it (or an error).
  void finish() {
    gst_app_src_end_of_stream(GST_APP_SRC(src));
    GstBus *bus = gst_element_get_bus(pipeline);
    GstMessage *msg = gst_bus_timed_pop_filtered(bus, 60 * GST_SECOND,
                                                 (GstMessageType) (GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
    if (!msg) error = "timeout";
    else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
      GError *e2 = nullptr;
      gst_message_parse_error(msg, &e2, nullptr);
      error = e2->message;
      g_error_free(e2);
    }
    if (msg) gst_message_unref(msg);
    gst_object_unref(bus);
  }
  // Calls fn(index) in the streaming thread as buffer `index` reaches element e's sink.
  void on_sink(std::function<void(int, GstBuffer *)> fn) {
    hook = std::move(fn);
    GstPad *pad = gst_element_get_static_pad(e, "sink");
    gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER,
        [](GstPad *, GstPadProbeInfo *info, gpointer d) -> GstPadProbeReturn {
          auto *self = static_cast<Runner *>(d);
          self->hook(self->seen++, GST_PAD_PROBE_INFO_BUFFER(info));
          return GST_PAD_PROBE_OK;
        }, this, nullptr);
    gst_object_unref(pad);
  }
  std::function<void(int, GstBuffer *)> hook;
  int seen = 0;
};

std::string gray_caps(int w, int h) {
  return "video/x-raw,format=GRAY8,width=" + std::to_string(w) + ",height=" + std::to_string(h) +
         ",framerate=30/1";
}
std::string rgb_caps(int w, int h) {
  return "video/x-raw,format=RGB,width=" + std::to_string(w) + ",height=" + std::to_string(h) +
         ",framerate=30/1";
}

cv::Mat gray_image() {
  cv::Mat g;
  cv::cvtColor(test_image(), g, cv::COLOR_BGR2GRAY);
  return g;
}

// Output Y of a GRAY8 frame that went through `middle`.
cv::Mat gray_out(GstBuffer *b, int w = kW, int h = kH) { return plane_of(b, "GRAY8", w, h, 0); }

}  // namespace

// ---------------------------------------------------------- against OpenCV on the Y plane

struct Reference {
  const char *element;
  std::function<void(const cv::Mat &, cv::Mat &)> opencv;
};

static const Reference kReferences[] = {
    {"uwgaussian", [](const cv::Mat &i, cv::Mat &o) { cv::GaussianBlur(i, o, cv::Size(), 0.4, 0.4, cv::BORDER_REFLECT_101); }},
    {"uwgaussian sigma=2.5", [](const cv::Mat &i, cv::Mat &o) { cv::GaussianBlur(i, o, cv::Size(), 2.5, 2.5, cv::BORDER_REFLECT_101); }},
    {"uwmedian", [](const cv::Mat &i, cv::Mat &o) { cv::medianBlur(i, o, 3); }},
    {"uwmedian window=7", [](const cv::Mat &i, cv::Mat &o) { cv::medianBlur(i, o, 7); }},
    {"uwbilateral", [](const cv::Mat &i, cv::Mat &o) { cv::bilateralFilter(i, o, -1, 2.0, 4.0); }},
    {"uwbilateral sigma-color=20 sigma-space=3", [](const cv::Mat &i, cv::Mat &o) { cv::bilateralFilter(i, o, -1, 20.0, 3.0); }},
    {"uwhisteq", [](const cv::Mat &i, cv::Mat &o) { cv::equalizeHist(i, o); }},
    {"uwclahe", [](const cv::Mat &i, cv::Mat &o) { cv::createCLAHE(2.0, cv::Size(8, 8))->apply(i, o); }},
    {"uwclahe clip-limit=6 tiles-x=4 tiles-y=3", [](const cv::Mat &i, cv::Mat &o) { cv::createCLAHE(6.0, cv::Size(4, 3))->apply(i, o); }},
};

TEST(YEnhancers, MatchOpenCVOnTheYPlane) {
  const cv::Mat img = test_image();
  for (const Reference &ref : kReferences) {
    for (const char *format : {"I420", "NV12", "GRAY8"}) {
      YRun r = run_y(img, format, ref.element);
      ASSERT_EQ(r.error, "") << ref.element;
      cv::Mat expected;
      ref.opencv(r.in_y, expected);
      EXPECT_EQ(max_abs_diff(r.out_y, expected), 0) << ref.element << " on " << format;
      EXPECT_GT(cv::norm(r.out_y, r.in_y, cv::NORM_L1), 0) << ref.element << " changed nothing";
    }
  }
}

TEST(YEnhancers, DeblurIsTheUnsharpFormula) {
  const cv::Mat img = test_image();
  for (double w : {1.0, 1.9, 4.0}) {
    const std::string el = "uwdeblur weight=" + std::to_string(w);
    YRun r = run_y(img, "I420", el);
    ASSERT_EQ(r.error, "");
    // The formula pixel by pixel, on OpenCV's 8-bit Gaussian of the same plane.
    cv::Mat blur8, expected(r.in_y.size(), CV_8U);
    cv::GaussianBlur(r.in_y, blur8, cv::Size(), 2.8, 2.8, cv::BORDER_REFLECT_101);
    for (int y = 0; y < expected.rows; ++y)
      for (int x = 0; x < expected.cols; ++x)
        expected.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(
            std::round((1 + w) * r.in_y.at<uint8_t>(y, x) - w * blur8.at<uint8_t>(y, x)), 0.0, 255.0));
    EXPECT_LE(max_abs_diff(r.out_y, expected), 1) << el;  // float rounding inside addWeighted
    EXPECT_GT(cv::norm(r.out_y, r.in_y, cv::NORM_L1), 0) << el;
  }
}

// A vertical step edge 50 -> 150: far from it nothing changes; next to it the output
// over- and undershoots by exactly the formula with a hand-made Gaussian kernel.
TEST(YEnhancers, UnsharpOnAStepEdge) {
  const int w = 101, h = 9, edge = 50;
  cv::Mat step(h, w, CV_8U, cv::Scalar(50));
  step.colRange(edge, w).setTo(150);
  Runner run("uwdeblur name=e", gray_caps(w, h));
  ASSERT_EQ(run.error, "");
  run.push(Runner::buffer_of(step, 0));
  run.finish();
  ASSERT_EQ(run.error, "");
  ASSERT_EQ(run.out.size(), 1u);
  const cv::Mat out = gray_out(run.out[0], w, h);
  const double sigma = 2.8, weight = 1.9;
  const int radius = 9;  // OpenCV's 8-bit kernel size for sigma 2.8: round(6 sigma + 1) | 1 = 19
  std::vector<double> k(2 * radius + 1);
  for (int i = -radius; i <= radius; ++i) k[i + radius] = std::exp(-i * i / (2 * sigma * sigma));
  const double sum = std::accumulate(k.begin(), k.end(), 0.0);
  for (int x = 0; x < w; ++x) {
    double blur = 0;
    for (int i = -radius; i <= radius; ++i) blur += k[i + radius] / sum * (x + i >= edge ? 150 : 50);
    const double in = x >= edge ? 150 : 50;
    const double expected = std::clamp((1 + weight) * in - weight * blur, 0.0, 255.0);
    // 1.5: OpenCV rounds the 8-bit blur (+-0.5, times the weight) and the result.
    EXPECT_NEAR(out.at<uint8_t>(h / 2, x), expected, 1.5) << "x = " << x;
  }
  EXPECT_EQ(out.at<uint8_t>(h / 2, 10), 50);   // far left: untouched
  EXPECT_EQ(out.at<uint8_t>(h / 2, 90), 150);  // far right: untouched
  EXPECT_LT(out.at<uint8_t>(h / 2, edge - 1), 30);   // undershoot
  EXPECT_GT(out.at<uint8_t>(h / 2, edge), 170);      // overshoot
}

// ---------------------------------------------------------- formats, chroma, memory

static const char *kYElements[] = {"uwgaussian sigma=1.5", "uwmedian", "uwbilateral sigma-color=10",
                                    "uwhisteq", "uwclahe", "uwdeblur"};

TEST(YEnhancers, ChromaUntouched) {
  const cv::Mat img = test_image();
  for (const char *format : {"I420", "YV12", "NV12", "NV21", "Y42B", "Y444"}) {
    RunResult a = run_on_image(img, format, "");
    ASSERT_EQ(a.buffers.size(), 1u);
    for (const char *el : kYElements) {
      RunResult b = run_on_image(img, format, el);
      ASSERT_EQ(b.error, "") << el << " " << format;
      ASSERT_EQ(b.buffers.size(), 1u);
      for (int p = 1; p < n_planes(format); ++p)
        EXPECT_EQ(max_abs_diff(plane_of(a.buffers[0], format, kW, kH, p),
                               plane_of(b.buffers[0], format, kW, kH, p)), 0)
            << el << " changed plane " << p << " of " << format;
      EXPECT_GT(cv::norm(plane_of(a.buffers[0], format, kW, kH, 0),
                         plane_of(b.buffers[0], format, kW, kH, 0), cv::NORM_L1), 0)
          << el << " did not change Y of " << format;
    }
  }
}

// Packed RGB goes through its luma: compare with OpenCV's own YCrCb round trip.
TEST(YEnhancers, PackedFormatsThroughTheirLuma) {
  const cv::Mat img = test_image();
  cv::Mat ycrcb, expected_bgr;
  cv::cvtColor(img, ycrcb, cv::COLOR_BGR2YCrCb);
  std::vector<cv::Mat> ch;
  cv::split(ycrcb, ch);
  cv::GaussianBlur(ch[0], ch[0], cv::Size(), 1.5, 1.5, cv::BORDER_REFLECT_101);
  cv::merge(ch, ycrcb);
  cv::cvtColor(ycrcb, expected_bgr, cv::COLOR_YCrCb2BGR);
  for (const char *format : {"BGR", "RGB", "BGRx", "RGBx", "xRGB", "xBGR", "BGRA", "RGBA"}) {
    RunResult b = run_on_image(img, format, "uwgaussian sigma=1.5 ! videoconvert ! video/x-raw,format=BGR");
    ASSERT_EQ(b.error, "") << format;
    ASSERT_EQ(b.buffers.size(), 1u);
    const cv::Mat out = plane_of(b.buffers[0], "BGR", kW, kH, 0);
    cv::Mat diff;
    cv::absdiff(out, expected_bgr, diff);
    // Only rounding of the YCrCb intermediate (OpenCV rounds Cr and Cb to 8 bits).
    EXPECT_LE(cv::norm(diff, cv::NORM_INF), 3) << format;
    EXPECT_LT(cv::mean(diff)[0], 0.7) << format;
  }
}

TEST(Enhancers, EveryFormatAtAnOddWidth) {
  const cv::Mat img = test_image();
  const char *y_formats[] = {"GRAY8", "I420", "YV12", "NV12", "NV21", "Y42B", "Y444",
                             "BGR", "RGB", "BGRx", "RGBx", "xRGB", "xBGR", "BGRA", "RGBA"};
  for (const char *el : kYElements)
    for (const char *format : y_formats) {
      RunResult r = run_on_image(img, format, el, 2);
      EXPECT_EQ(r.error, "") << el << " " << format;
      EXPECT_EQ(r.buffers.size(), 2u) << el << " " << format;
    }
  const char *c_formats[] = {"BGR", "RGB", "BGRx", "RGBx", "xRGB", "xBGR", "BGRA", "RGBA", "I420", "NV12"};
  for (const char *el : {"uwwb", "uwmbwb"})
    for (const char *format : c_formats) {
      RunResult r = run_on_image(img, format, el, 2);
      EXPECT_EQ(r.error, "") << el << " " << format;
      EXPECT_EQ(r.buffers.size(), 2u) << el << " " << format;
    }
}

// The colour enhancers give the same picture from I420 as from RGB (up to the chroma
// subsampling of the I420 round trip), so decodebin ! uwwb needs no videoconvert.
TEST(ColorEnhancers, I420AndNV12AgreeWithRGB) {
  const cv::Mat img = test_image();
  for (const char *format : {"I420", "NV12"}) {
    RunResult direct = run_on_image(img, format, "uwwb ! videoconvert ! video/x-raw,format=BGR");
    RunResult via_rgb = run_on_image(img, format,
        std::string("videoconvert ! video/x-raw,format=RGB ! uwwb ! videoconvert ! video/x-raw,format=") +
        format + " ! videoconvert ! video/x-raw,format=BGR");
    ASSERT_EQ(direct.error + via_rgb.error, "");
    ASSERT_EQ(direct.buffers.size(), 1u);
    cv::Mat diff;
    cv::absdiff(plane_of(direct.buffers[0], "BGR", kW, kH, 0), plane_of(via_rgb.buffers[0], "BGR", kW, kH, 0), diff);
    EXPECT_LT(cv::mean(diff)[0], 2.0) << format;
  }
}

TEST(YEnhancers, InPlaceKeepsTheSameMemory) {
  const cv::Mat g = gray_image();
  for (const char *el : kYElements) {
    std::vector<const void *> before, after;
    Runner run(std::string(el) + " name=e ! identity name=after", gray_caps(kW, kH));
    ASSERT_EQ(run.error, "");
    GstElement *id = gst_bin_get_by_name(GST_BIN(run.pipeline), "after");
    auto data_of = [](GstBuffer *b) {
      GstMapInfo m;
      gst_buffer_map(b, &m, GST_MAP_READ);
      const void *p = m.data;
      gst_buffer_unmap(b, &m);
      return p;
    };
    run.on_sink([&](int, GstBuffer *b) { before.push_back(data_of(b)); });
    GstPad *pad = gst_element_get_static_pad(id, "sink");
    gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER,
        [](GstPad *, GstPadProbeInfo *info, gpointer d) -> GstPadProbeReturn {
          GstMapInfo m;
          gst_buffer_map(GST_PAD_PROBE_INFO_BUFFER(info), &m, GST_MAP_READ);
          static_cast<std::vector<const void *> *>(d)->push_back(m.data);
          gst_buffer_unmap(GST_PAD_PROBE_INFO_BUFFER(info), &m);
          return GST_PAD_PROBE_OK;
        }, &after, nullptr);
    gst_object_unref(pad);
    gst_object_unref(id);
    for (int i = 0; i < 3; ++i) run.push(Runner::buffer_of(g, i));
    run.finish();
    ASSERT_EQ(run.error, "") << el;
    ASSERT_EQ(before.size(), 3u);
    EXPECT_EQ(before, after) << el << " wrote into new memory";
  }
}

// ---------------------------------------------------------- live properties, passthrough

TEST(YEnhancers, PropertyChangeWhilePlayingTakesEffect) {
  const cv::Mat g = gray_image();
  Runner run("uwgaussian name=e", gray_caps(kW, kH));
  ASSERT_EQ(run.error, "");
  // Frame 3 reaches the element with sigma 3 set from the streaming thread, PLAYING.
  run.on_sink([&](int i, GstBuffer *) {
    if (i == 3) g_object_set(run.e, "sigma", 3.0, NULL);
  });
  for (int i = 0; i < 6; ++i) run.push(Runner::buffer_of(g, i));
  run.finish();
  ASSERT_EQ(run.error, "");
  ASSERT_EQ(run.out.size(), 6u);
  cv::Mat small, large;
  cv::GaussianBlur(g, small, cv::Size(), 0.4, 0.4, cv::BORDER_REFLECT_101);
  cv::GaussianBlur(g, large, cv::Size(), 3.0, 3.0, cv::BORDER_REFLECT_101);
  for (int i = 0; i < 6; ++i)
    EXPECT_EQ(max_abs_diff(gray_out(run.out[i]), i < 3 ? small : large), 0) << "frame " << i;
}

TEST(YEnhancers, PassthroughAtTheIdentitySetting) {
  const cv::Mat g = gray_image();
  for (const char *el : {"uwdeblur weight=0", "uwgaussian sigma=0", "uwmedian window=1"}) {
    Runner run(std::string(el) + " name=e", gray_caps(kW, kH));
    ASSERT_EQ(run.error, "");
    std::vector<bool> passthrough;
    run.on_sink([&](int i, GstBuffer *) {
      // The state the previous frame left, then switch back to a real filter at frame 3.
      passthrough.push_back(gst_base_transform_is_passthrough(GST_BASE_TRANSFORM(run.e)));
      if (i == 3) {
        if (g_str_has_prefix(el, "uwdeblur")) g_object_set(run.e, "weight", 1.9, NULL);
        else if (g_str_has_prefix(el, "uwgaussian")) g_object_set(run.e, "sigma", 1.0, NULL);
        else g_object_set(run.e, "window", 3, NULL);
      }
    });
    for (int i = 0; i < 6; ++i) run.push(Runner::buffer_of(g, i));
    run.finish();
    ASSERT_EQ(run.error, "") << el;
    ASSERT_EQ(run.out.size(), 6u);
    EXPECT_TRUE(passthrough[1] && passthrough[2] && passthrough[3]) << el;
    EXPECT_FALSE(passthrough[5]) << el << " stayed passthrough";
    for (int i = 0; i < 3; ++i) EXPECT_EQ(max_abs_diff(gray_out(run.out[i]), g), 0) << el;
    EXPECT_GT(cv::norm(gray_out(run.out[5]), g, cv::NORM_L1), 0) << el;
  }
}

// ---------------------------------------------------------- metas

TEST(Enhancers, MetasPassThroughAndTimingIsAppended) {
  const cv::Mat img = test_image();
  cv::Mat rgb;
  cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB);
  for (const char *el : {"uwclahe", "uwdeblur", "uwgaussian", "uwwb", "uwmbwb", "uwhisteq"}) {
    // The second run keeps an extra ref on each buffer, so basetransform must copy it.
    for (bool shared : {false, true}) {
      Runner run(std::string(el) + " name=e", rgb_caps(kW, kH));
      ASSERT_EQ(run.error, "");
      std::vector<GstBuffer *> held;
      for (int i = 0; i < 2; ++i) {
        GstBuffer *b = Runner::buffer_of(rgb, i);
        UwMarkerMeta *truth = uw_buffer_add_marker_meta(b, "uwscenesrc", kW, kH);
        truth->flags = UW_MARKER_META_FLAG_TRUTH;
        UwMarker m;
        uw_marker_init(&m);
        m.id = 17;
        uw_marker_meta_add_marker(truth, &m);
        uw_buffer_add_timing(b, "upstream", 42);
        if (shared) held.push_back(gst_buffer_ref(b));
        run.push(b);
      }
      run.finish();
      for (GstBuffer *b : held) gst_buffer_unref(b);
      ASSERT_EQ(run.error, "") << el;
      ASSERT_EQ(run.out.size(), 2u);
      for (GstBuffer *b : run.out) {
        UwMarkerMeta *truth = uw_buffer_get_truth_meta(b);
        ASSERT_NE(truth, nullptr) << el << " lost the truth meta (shared " << shared << ")";
        ASSERT_EQ(uw_marker_meta_n_markers(truth), 1u);
        EXPECT_EQ(uw_marker_meta_get_marker(truth, 0)->id, 17);
        UwTimingMeta *t = uw_buffer_get_timing_meta(b);
        ASSERT_NE(t, nullptr);
        ASSERT_EQ(t->entries->len, 2u) << el;
        EXPECT_STREQ(g_quark_to_string(g_array_index(t->entries, UwTiming, 0).element), "upstream");
        EXPECT_STREQ(g_quark_to_string(g_array_index(t->entries, UwTiming, 1).element), "e");
      }
    }
  }
}

// ---------------------------------------------------------- bad settings

TEST(Enhancers, BadSettingsFailWithAClearError) {
  const cv::Mat img = test_image();
  RunResult a = run_on_image(img, "I420", "uwmedian window=4");
  EXPECT_NE(a.error.find("window (4) must be odd"), std::string::npos) << a.error;
  RunResult b = run_on_image(img, "RGB", "uwwb black-percentile=60 white-percentile=40");
  EXPECT_NE(b.error.find("black-percentile (60) must be below white-percentile (40)"), std::string::npos) << b.error;
  RunResult c = run_on_image(img, "I420", "uwmbwb black-percentile=97 white-percentile=3");
  EXPECT_NE(c.error.find("black-percentile (97)"), std::string::npos) << c.error;
  RunResult d = run_on_image(cv::Mat(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)), "GRAY8", "uwclahe tiles-x=8");
  EXPECT_NE(d.error.find("tile grid 8x8 is finer than the 4x4 frame"), std::string::npos) << d.error;
}

// ---------------------------------------------------------- the percentile stretch

// Independent percentile: sort the values; low = the value at rank floor(b N), high =
// the value at rank ceil(w N) - 1 (see white_balance.hpp for the definition).
static std::pair<int, int> sorted_percentiles(std::vector<uint8_t> v, double black, double white) {
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size());
  const size_t lo = std::min(v.size() - 1, static_cast<size_t>(std::floor(black / 100 * n)));
  const size_t hi = static_cast<size_t>(std::max(1.0, std::ceil(white / 100 * n))) - 1;
  return {v[lo], v[hi]};
}

static uint8_t stretched(int v, int lo, int hi) {
  return static_cast<uint8_t>(std::clamp(std::round((v - lo) * 255.0 / (hi - lo)), 0.0, 255.0));
}

// Each channel a known histogram: 100 columns of values, so every percentile is a count.
TEST(WhiteBalance, PercentileStretchOnAKnownHistogram) {
  const int w = 100, h = 3;
  cv::Mat rgb(h, w, CV_8UC3);
  for (int x = 0; x < w; ++x) {
    // R: 1 pixel of 0, 1 of 5, then 10..(10+95), 2 of 250: the 2nd percentile is 10 and the 98th 105.
    int r = x == 0 ? 0 : x == 1 ? 5 : x >= 98 ? 250 : 10 + (x - 2);
    int g = 60 + x;             // 60..159
    int b = 30 + (x * 37) % 100; // a permutation of 30..129
    for (int y = 0; y < h; ++y) rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(r, g, b);
  }
  // The lib function alone against the definition.
  uwar::enhance::RgbHistograms hist;
  uwar::enhance::rgb_histograms(rgb, uwar::imgproc::PackedLayout{3, 0, 1, 2}, hist);
  uwar::enhance::RgbStretch s = uwar::enhance::percentile_stretch(hist, 2, 98);
  EXPECT_EQ(s.low[0], 10);
  EXPECT_EQ(s.high[0], 105);
  EXPECT_EQ(s.low[1], 62);
  EXPECT_EQ(s.high[1], 157);
  EXPECT_EQ(s.low[2], 32);
  EXPECT_EQ(s.high[2], 127);
  s = uwar::enhance::percentile_stretch(hist, 0, 100);
  EXPECT_EQ(s.low[0], 0);
  EXPECT_EQ(s.high[0], 250);

  // Through the element, every pixel against the hand-computed map.
  for (auto [black, white] : {std::pair{2.0, 98.0}, std::pair{0.0, 100.0}, std::pair{3.0, 97.0}}) {
    Runner run("uwwb name=e black-percentile=" + std::to_string(black) + " white-percentile=" + std::to_string(white),
               rgb_caps(w, h));
    ASSERT_EQ(run.error, "");
    run.push(Runner::buffer_of(rgb, 0));
    run.finish();
    ASSERT_EQ(run.error, "");
    const cv::Mat out = plane_of(run.out[0], "RGB", w, h, 0);
    for (int c = 0; c < 3; ++c) {
      std::vector<uint8_t> vals;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) vals.push_back(rgb.at<cv::Vec3b>(y, x)[c]);
      auto [lo, hi] = sorted_percentiles(vals, black, white);
      for (int x = 0; x < w; ++x)
        ASSERT_EQ(out.at<cv::Vec3b>(1, x)[c], stretched(rgb.at<cv::Vec3b>(1, x)[c], lo, hi))
            << "channel " << c << " x " << x << " at " << black << "/" << white;
    }
  }
}

// ---------------------------------------------------------- MBUWWB feedback

namespace {

// An RGB frame whose background has a strong blue-green cast and a gradient, and (with
// a marker) a paper card of one colour holding a DICT_6X6_250 marker of another.
const cv::Vec3b kPaper(200, 190, 170), kInk(40, 55, 70);  // R, G, B
const cv::Rect kCard(220, 140, 200, 200);

cv::Mat mbwb_frame(bool with_marker) {
  const int w = 640, h = 480;
  cv::Mat rgb(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(5 + 30 * x / w, 110 + 120 * y / h, 140 + 100 * x / w);
  if (with_marker) {
    rgb(kCard).setTo(kPaper);
    cv::Mat marker;
    uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_250), 7, 150, marker);
    for (int y = 0; y < 150; ++y)
      for (int x = 0; x < 150; ++x)
        rgb.at<cv::Vec3b>(kCard.y + 25 + y, kCard.x + 25 + x) = marker.at<uint8_t>(y, x) ? kPaper : kInk;
  }
  return rgb;
}

// The whole-frame stretch by the sorted-values definition, applied to `in`.
cv::Mat whole_image_stretch(const cv::Mat &in, double black, double white) {
  cv::Mat out = in.clone();
  for (int c = 0; c < 3; ++c) {
    std::vector<uint8_t> vals;
    vals.reserve(in.total());
    for (int y = 0; y < in.rows; ++y)
      for (int x = 0; x < in.cols; ++x) vals.push_back(in.at<cv::Vec3b>(y, x)[c]);
    auto [lo, hi] = sorted_percentiles(vals, black, white);
    for (int y = 0; y < in.rows; ++y)
      for (int x = 0; x < in.cols; ++x) out.at<cv::Vec3b>(y, x)[c] = stretched(in.at<cv::Vec3b>(y, x)[c], lo, hi);
  }
  return out;
}

}  // namespace

TEST(Mbwb, GainsFollowTheMarkersTheDetectorReports) {
  const cv::Mat marked = mbwb_frame(true), plain = mbwb_frame(false);
  const std::vector<cv::Mat> frames = {marked, marked, plain, plain, plain};
  std::map<std::string, std::vector<cv::Mat>> outputs;
  for (const char *fallback : {"whole-image", "hold"}) {
    Runner run(std::string("uwmbwb name=e fallback=") + fallback + " ! arucodetect dictionary=DICT_6X6_250",
               rgb_caps(640, 480));
    ASSERT_EQ(run.error, "");
    for (size_t i = 0; i < frames.size(); ++i) run.push(Runner::buffer_of(frames[i], i));
    run.finish();
    ASSERT_EQ(run.error, "");
    ASSERT_EQ(run.out.size(), frames.size());
    ASSERT_EQ(markers_of(run.out[0]).size(), 1u) << "the detector must see the marker on frame 0";
    EXPECT_EQ(markers_of(run.out[0])[0].id, 7);
    EXPECT_EQ(markers_of(run.out[2]).size(), 0u);
    for (GstBuffer *b : run.out) outputs[fallback].push_back(plane_of(b, "RGB", 640, 480, 0));
  }
  for (const char *fallback : {"whole-image", "hold"}) {
    const auto &out = outputs[fallback];
    // Frame 0: no marker known yet, the whole frame's stretch (3/97).
    EXPECT_EQ(max_abs_diff(out[0], whole_image_stretch(marked, 3, 97)), 0) << fallback;
    // Frame 1: the marker region holds only ink and paper, so per channel low = ink and
    // high = paper: ink -> 0, paper -> 255, and the background by the same line.
    for (int y = 0; y < 480; y += 7)
      for (int x = 0; x < 640; x += 5)
        for (int c = 0; c < 3; ++c)
          ASSERT_EQ(out[1].at<cv::Vec3b>(y, x)[c], stretched(marked.at<cv::Vec3b>(y, x)[c], kInk[c], kPaper[c]))
              << fallback << " frame 1 at " << x << "," << y << " channel " << c;
    EXPECT_EQ(out[1].at<cv::Vec3b>(kCard.y + 30, kCard.x + 30), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(out[1].at<cv::Vec3b>(kCard.y + 5, kCard.x + 5), cv::Vec3b(255, 255, 255));
  }
  // Frames 3 and 4: the marker is gone (frame 2 showed none).
  EXPECT_EQ(max_abs_diff(outputs["whole-image"][3], whole_image_stretch(plain, 3, 97)), 0);
  EXPECT_EQ(max_abs_diff(outputs["whole-image"][4], whole_image_stretch(plain, 3, 97)), 0);
  // hold: frame 2 still used the marker region of frame 1; 3 and 4 keep those gains.
  EXPECT_EQ(max_abs_diff(outputs["hold"][3], outputs["hold"][2]), 0);
  EXPECT_EQ(max_abs_diff(outputs["hold"][4], outputs["hold"][2]), 0);
  EXPECT_GT(max_abs_diff(outputs["hold"][3], outputs["whole-image"][3]), 10);
}

// Quads from a detector behind a videoscale (half size) are scaled to the stream's size.
TEST(Mbwb, QuadsFromAScaledFrame) {
  const cv::Mat marked = mbwb_frame(true);
  Runner r2("uwmbwb name=e ! videoscale ! video/x-raw,width=320,height=240 ! arucodetect dictionary=DICT_6X6_250",
            rgb_caps(640, 480));
  ASSERT_EQ(r2.error, "");
  for (int i = 0; i < 3; ++i) r2.push(Runner::buffer_of(marked, i));
  r2.finish();
  ASSERT_EQ(r2.error, "");
  ASSERT_EQ(r2.out.size(), 3u);
  // Frame 1 was stretched by the marker region found at half size: ink -> 0.
  const cv::Mat out1 = plane_of(r2.out[1], "RGB", 320, 240, 0);
  EXPECT_EQ(out1.at<cv::Vec3b>((kCard.y + 40) / 2, (kCard.x + 40) / 2), cv::Vec3b(0, 0, 0));
  const cv::Mat out0 = plane_of(r2.out[0], "RGB", 320, 240, 0);
  EXPECT_NE(out0.at<cv::Vec3b>((kCard.y + 40) / 2, (kCard.x + 40) / 2), cv::Vec3b(0, 0, 0));
}

// ---------------------------------------------------------- marker gain on real photos

namespace {

struct Truth {
  int id;
  cv::Point2f corners[4];
};

std::vector<Truth> ground_truth(const std::string &image) {
  cv::FileStorage fs(data_path("markers/opencv/ground_truth.json"), cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  std::vector<Truth> out;
  cv::FileNode markers = fs[image]["markers"];
  for (auto it = markers.begin(); it != markers.end(); ++it) {
    Truth t;
    t.id = (int) (*it)["id"];
    cv::FileNode c = (*it)["corners"];
    for (int k = 0; k < 4; ++k) t.corners[k] = cv::Point2f((float) c[k][0], (float) c[k][1]);
    out.push_back(t);
  }
  return out;
}

// Haze in the chapter's sense: the scene seen through turbid water. Contrast cut to
// 15 %, a blue-green veil, red absorbed, a slight blur and sensor noise (seeded).
cv::Mat hazy(const cv::Mat &bgr) {
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3, 1.0 / 255);
  const cv::Scalar attenuation(1.0, 0.85, 0.35), veil(0.55, 0.50, 0.12);  // B, G, R
  const double t = 0.15;
  std::vector<cv::Mat> ch;
  cv::split(f, ch);
  for (int c = 0; c < 3; ++c) ch[c] = ch[c] * (t * attenuation[c]) + veil[c] * (1 - t);
  cv::merge(ch, f);
  cv::GaussianBlur(f, f, cv::Size(), 1.2);
  cv::Mat noise(f.size(), CV_32FC3);
  cv::RNG rng(2024);
  rng.fill(noise, cv::RNG::NORMAL, 0, 1.2 / 255);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8UC3, 255);
  return out;
}

struct Score {
  int hits = 0, false_positives = 0;
};

Score score(const std::vector<Found> &found, const std::vector<Truth> &truth) {
  Score s;
  for (const Found &f : found) {
    bool hit = false;
    for (const Truth &t : truth) {
      if (t.id != f.id) continue;
      double err = 0;
      for (int k = 0; k < 4; ++k)
        err = std::max(err, (double) cv::norm(cv::Point2f(f.corners[2 * k], f.corners[2 * k + 1]) - t.corners[k]));
      // 5 px: a few percent of these ~45 px markers, after blur and noise.
      if (err <= 5.0) hit = true;
    }
    hit ? ++s.hits : ++s.false_positives;
  }
  return s;
}

}  // namespace

TEST(MarkerGain, EnhancersFindMoreMarkersInHazyPhotos) {
  UW_REQUIRE_DATA();
  const std::string detector = "arucodetect dictionary=DICT_6X6_250";
  const char *images[] = {"singlemarkersoriginal.jpg", "choriginal.jpg"};
  const char *enhancers[] = {"uwclahe", "uwwb", "uwmbwb", "uwdeblur"};
  std::map<std::string, Score> totals;
  int n_truth = 0;
  for (const char *name : images) {
    const std::vector<Truth> truth = ground_truth(name);
    ASSERT_FALSE(truth.empty()) << name;
    n_truth += truth.size();
    const cv::Mat degraded = hazy(load_bgr(std::string("markers/opencv/") + name));
    std::vector<std::string> chains = {""};
    for (const char *e : enhancers) chains.push_back(e);
    for (const std::string &e : chains) {
      // Three frames: uwmbwb steers by the previous frame's markers; score the last.
      RunResult r = run_on_image(degraded, "BGR", (e.empty() ? "" : e + " ! ") + detector, 3);
      ASSERT_EQ(r.error, "") << e;
      ASSERT_EQ(r.buffers.size(), 3u);
      Score s = score(markers_of(r.buffers.back()), truth);
      totals[e].hits += s.hits;
      totals[e].false_positives += s.false_positives;
      std::printf("  %-26s %-10s %d of %zu ground-truth markers, %d false\n", name,
                  e.empty() ? "(none)" : e.c_str(), s.hits, truth.size(), s.false_positives);
    }
  }
  for (const char *e : enhancers) {
    EXPECT_GT(totals[e].hits, totals[""].hits) << e << " found no more than the bare detector ("
                                               << totals[""].hits << " of " << n_truth << ")";
    EXPECT_EQ(totals[e].false_positives, 0) << e;
  }
  EXPECT_EQ(totals[""].false_positives, 0);
}

// The SIMD luma path of packed RGB is bit-exact with the scalar definition, for every
// byte order, at widths that leave a scalar tail, on padded (strided) views.
TEST(PackedLuma, SimdMatchesTheScalarDefinition) {
  const uwar::imgproc::PackedLayout layouts[] = {{3, 0, 1, 2}, {3, 2, 1, 0}, {4, 0, 1, 2}, {4, 2, 1, 0},
                                        {4, 1, 2, 3}, {4, 3, 2, 1}};
  cv::RNG rng(3);
  for (const auto &l : layouts)
    for (int w : {1, 15, 16, 17, 641}) {
      cv::Mat big(9, w + 5, CV_8UC(l.pixel_stride));
      rng.fill(big, cv::RNG::UNIFORM, 0, 256);
      cv::Mat packed = big.colRange(0, w);  // padded rows
      cv::Mat y_simd, y_ref;
      uwar::enhance::packed_luma(packed, l, y_simd);
      uwar::imgproc::packed_to_gray(packed, l, y_ref);
      ASSERT_EQ(cv::norm(y_simd, y_ref, cv::NORM_INF), 0) << l.pixel_stride << " " << l.r << " w " << w;
      // Add-back: the scalar formula, saturating; the padding byte untouched.
      cv::Mat y_new(packed.size(), CV_8UC1);
      rng.fill(y_new, cv::RNG::UNIFORM, 0, 256);
      cv::Mat expected = packed.clone();
      for (int r = 0; r < packed.rows; ++r)
        for (int x = 0; x < w; ++x) {
          uint8_t *p = expected.ptr<uint8_t>(r) + x * l.pixel_stride;
          const int d = y_new.at<uint8_t>(r, x) - y_ref.at<uint8_t>(r, x);
          for (int c : {l.r, l.g, l.b}) p[c] = cv::saturate_cast<uint8_t>(p[c] + d);
        }
      uwar::enhance::apply_luma_change(packed, l, y_new);
      ASSERT_EQ(cv::norm(packed, expected, cv::NORM_INF), 0) << l.pixel_stride << " " << l.r << " w " << w;
      // Unchanged luma is a no-op.
      cv::Mat before = packed.clone(), y_same;
      uwar::enhance::packed_luma(packed, l, y_same);
      uwar::enhance::apply_luma_change(packed, l, y_same);
      ASSERT_EQ(cv::norm(packed, before, cv::NORM_INF), 0);
    }
}

// The 4:2:0 <-> RGB helper of the colour enhancers: OpenCV's I420 conversion whatever the
// planes' layout (in place on OpenCV's layout, through a copy otherwise, NV12 too).
TEST(Yuv420Rgb, AnyPlaneLayoutGivesOpenCVsConversion) {
  const int w = 64, h = 48;
  cv::Mat rgb(h, w, CV_8UC3);
  cv::RNG(5).fill(rgb, cv::RNG::UNIFORM, 0, 256);
  cv::Mat packed_i420, expected_rgb;
  cv::cvtColor(rgb, packed_i420, cv::COLOR_RGB2YUV_I420);
  cv::cvtColor(packed_i420, expected_rgb, cv::COLOR_YUV2RGB_I420);
  const cv::Mat u_ref(h / 2, w / 2, CV_8UC1, packed_i420.ptr(h)),
      v_ref(h / 2, w / 2, CV_8UC1, packed_i420.ptr(h) + (w / 2) * (h / 2));
  uwar::imgproc::Yuv420Rgb conv;
  cv::Mat out_rgb;
  {  // OpenCV's own layout: read and written in place
    cv::Mat frame = packed_i420.clone();
    uwar::imgproc::Yuv420Views v{frame.rowRange(0, h), cv::Mat(h / 2, w / 2, CV_8UC1, frame.ptr(h)),
                                 cv::Mat(h / 2, w / 2, CV_8UC1, frame.ptr(h) + (w / 2) * (h / 2)), {}};
    conv.to_rgb(v, out_rgb);
    EXPECT_EQ(cv::norm(out_rgb, expected_rgb, cv::NORM_INF), 0);
    conv.from_rgb(rgb, v);
    EXPECT_EQ(cv::norm(frame, packed_i420, cv::NORM_INF), 0);
  }
  {  // padded strides, separate planes
    cv::Mat y_big(h, w + 8, CV_8UC1, cv::Scalar(0)), u_big(h / 2, w / 2 + 4, CV_8UC1, cv::Scalar(0)),
        v_big(h / 2, w / 2 + 4, CV_8UC1, cv::Scalar(0));
    uwar::imgproc::Yuv420Views v{y_big.colRange(0, w), u_big.colRange(0, w / 2), v_big.colRange(0, w / 2), {}};
    packed_i420.rowRange(0, h).copyTo(v.y);
    u_ref.copyTo(v.u);
    v_ref.copyTo(v.v);
    conv.to_rgb(v, out_rgb);
    EXPECT_EQ(cv::norm(out_rgb, expected_rgb, cv::NORM_INF), 0);
    v.y.setTo(0); v.u.setTo(0); v.v.setTo(0);
    conv.from_rgb(rgb, v);
    EXPECT_EQ(cv::norm(v.y, packed_i420.rowRange(0, h), cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(v.u, u_ref, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(v.v, v_ref, cv::NORM_INF), 0);
    EXPECT_EQ(cv::countNonZero(y_big.colRange(w, w + 8)), 0);  // padding untouched
  }
  {  // NV12
    cv::Mat y = packed_i420.rowRange(0, h).clone(), uv;
    const cv::Mat planes[2] = {u_ref, v_ref};
    cv::merge(planes, 2, uv);
    uwar::imgproc::Yuv420Views v{y, {}, {}, uv};
    conv.to_rgb(v, out_rgb);
    EXPECT_EQ(cv::norm(out_rgb, expected_rgb, cv::NORM_INF), 0);
    cv::Mat uv_expected = uv.clone();
    v.uv.setTo(0);
    conv.from_rgb(rgb, v);
    EXPECT_EQ(cv::norm(v.uv, uv_expected, cv::NORM_INF), 0);
  }
}

// At even sizes the colour enhancers take I420/NV12 through OpenCV's conversions: the
// element's output is exactly Yuv420Rgb -> the lib's white balance -> back, on the
// frame it was given (videoconvert's, taken through identity).
TEST(ColorEnhancers, EvenSizedYuvIsTheLibraryRoundTrip) {
  const int w = 640, h = 480;
  const cv::Mat img = test_image(w, h);
  for (const char *format : {"I420", "NV12"}) {
    RunResult in = run_on_image(img, format, "identity");
    RunResult out = run_on_image(img, format, "uwwb");
    ASSERT_EQ(in.error + out.error, "");
    ASSERT_EQ(in.buffers.size(), 1u);
    ASSERT_EQ(out.buffers.size(), 1u);
    const bool nv12 = std::string(format) == "NV12";
    uwar::imgproc::Yuv420Views v;
    v.y = plane_of(in.buffers[0], format, w, h, 0);
    if (nv12) {
      v.uv = plane_of(in.buffers[0], format, w, h, 1);
    } else {
      v.u = plane_of(in.buffers[0], format, w, h, 1);
      v.v = plane_of(in.buffers[0], format, w, h, 2);
    }
    uwar::imgproc::Yuv420Rgb conv;
    cv::Mat rgb, lut;
    uwar::enhance::RgbHistograms hist;
    conv.to_rgb(v, rgb);
    uwar::enhance::white_balance(rgb, uwar::imgproc::PackedLayout{3, 0, 1, 2}, 2, 98, hist, lut);
    conv.from_rgb(rgb, v);
    EXPECT_EQ(max_abs_diff(plane_of(out.buffers[0], format, w, h, 0), v.y), 0) << format;
    if (nv12) {
      EXPECT_EQ(max_abs_diff(plane_of(out.buffers[0], format, w, h, 1), v.uv), 0) << format;
    } else {
      EXPECT_EQ(max_abs_diff(plane_of(out.buffers[0], format, w, h, 1), v.u), 0) << format;
      EXPECT_EQ(max_abs_diff(plane_of(out.buffers[0], format, w, h, 2), v.v), 0) << format;
    }
    // And it did something: a white balance of this image changes it.
    EXPECT_GT(max_abs_diff(plane_of(out.buffers[0], format, w, h, 0), plane_of(in.buffers[0], format, w, h, 0)), 5);
  }
}

// ---------------------------------------------------------------------------------------
// uwar::enhance::Clahe (ours, allocation-free) against cv::CLAHE of the installed OpenCV:
// the same bytes on every path (tile LUTs with and without clipping, OpenCV's reflected
// padding when the size is not a multiple of the grid, grids finer than the image, packed
// and per-pixel LUT gathers, SIMD and scalar columns), on a strided plane-like view.
namespace {

cv::Mat opencv_clahe(const cv::Mat &src, double clip, int tx, int ty) {
  cv::Mat out;
  cv::createCLAHE(clip, cv::Size(tx, ty))->apply(src, out);
  return out;
}

// Ours on a header over a buffer with 11 bytes of padding after each row (as a GStreamer
// plane), compared with OpenCV on a continuous copy; the padding must stay untouched.
void expect_clahe_equal(uwar::imgproc::Clahe &clahe, const cv::Mat &img, double clip, int tx, int ty,
                        const std::string &what) {
  const int pad = 11;
  std::vector<uint8_t> buf((size_t) (img.cols + pad) * img.rows, 0xA5);
  cv::Mat view(img.rows, img.cols, CV_8UC1, buf.data(), img.cols + pad);
  img.copyTo(view);
  clahe.apply(view, clip, tx, ty);
  const cv::Mat expected = opencv_clahe(img.clone(), clip, tx, ty);
  const std::string where = what + " " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                            " clip " + std::to_string(clip) + " tiles " + std::to_string(tx) + "x" + std::to_string(ty);
  ASSERT_EQ(cv::norm(view, expected, cv::NORM_INF), 0) << where;
  for (int y = 0; y < img.rows; ++y)
    for (int k = 0; k < pad; ++k)
      ASSERT_EQ(buf[(size_t) y * (img.cols + pad) + img.cols + k], 0xA5) << where << ": row padding written";
}

// Random, low-contrast (clipping everywhere), flat, and a diagonal gradient.
std::vector<std::pair<std::string, cv::Mat>> clahe_images(int w, int h, cv::RNG &rng) {
  cv::Mat uniform(h, w, CV_8UC1), low(h, w, CV_8UC1), grad(h, w, CV_8UC1);
  rng.fill(uniform, cv::RNG::UNIFORM, 0, 256);
  rng.fill(low, cv::RNG::NORMAL, 100, 6);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) grad.at<uint8_t>(y, x) = (uint8_t) ((3 * x + 5 * y) / 7 % 256);
  return {{"uniform", uniform}, {"low-contrast", low}, {"flat", cv::Mat(h, w, CV_8UC1, cv::Scalar(90))},
          {"gradient", grad}};
}

const double kClaheClips[] = {0, 0.5, 1, 2, 4, 6, 40, 256};

}  // namespace

TEST(Clahe, SameAsOpenCVOnEverySetting) {
  cv::RNG rng(11);
  uwar::imgproc::Clahe clahe;  // one object: every size and grid change reconfigures it
  const int grids[][2] = {{1, 1}, {2, 3}, {8, 8}, {4, 3}, {16, 9}, {7, 5}, {256, 256}};
  // Multiples of the grids and not, odd widths, fewer pixels than tiles, single rows/columns.
  const int sizes[][2] = {{640, 480}, {641, 481}, {255, 257}, {17, 13}, {7, 9}, {3, 2}, {1, 1}, {33, 1}, {1, 33}};
  for (const auto &s : sizes)
    for (const auto &[name, img] : clahe_images(s[0], s[1], rng))
      for (double clip : kClaheClips)
        for (const auto &g : grids) expect_clahe_equal(clahe, img, clip, g[0], g[1], name);
}

TEST(Clahe, SameAsOpenCVAtVideoSizes) {
  cv::RNG rng(12);
  uwar::imgproc::Clahe clahe;
  const int grids[][2] = {{8, 8}, {4, 3}, {16, 9}, {256, 256}};
  for (const cv::Size size : {cv::Size(1920, 1080), cv::Size(1280, 720), cv::Size(1921, 1079)}) {
    cv::Mat img;
    cv::cvtColor(test_image(size.width, size.height), img, cv::COLOR_BGR2GRAY);
    for (double clip : {0.0, 2.0, 6.0, 40.0})
      for (const auto &g : grids) expect_clahe_equal(clahe, img, clip, g[0], g[1], "test image");
  }
}

TEST(Clahe, SameAsOpenCVOnRandomSettings) {
  cv::RNG rng(13);
  uwar::imgproc::Clahe clahe;
  for (int i = 0; i < 400; ++i) {
    const int w = 1 + rng.uniform(0, 300), h = 1 + rng.uniform(0, 200);
    const bool coarse = i % 2 == 0;
    const int tx = 1 + rng.uniform(0, coarse ? 16 : 256), ty = 1 + rng.uniform(0, coarse ? 16 : 256);
    const double clip = i % 5 == 0 ? 0.0 : rng.uniform(0.0, 256.0);
    cv::Mat img(h, w, CV_8UC1);
    rng.fill(img, cv::RNG::NORMAL, rng.uniform(0, 256), rng.uniform(1, 60));
    expect_clahe_equal(clahe, img, clip, tx, ty, "random #" + std::to_string(i));
  }
}

TEST(Clahe, SameAsOpenCVOnUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  std::vector<cv::String> files, more;
  cv::glob(uwtest::data_path("underwater/suim/*.jpg"), files);
  cv::glob(uwtest::data_path("underwater/euvp/*.jpg"), more);
  files.insert(files.end(), more.begin(), more.end());
  ASSERT_GE(files.size(), 30u);
  uwar::imgproc::Clahe clahe;
  for (const auto &f : files) {
    const cv::Mat gray = cv::imread(f, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty()) << f;
    for (double clip : {0.0, 2.0, 6.0, 40.0})
      for (const auto &g : {cv::Size(8, 8), cv::Size(4, 3), cv::Size(16, 9), cv::Size(256, 256)})
        expect_clahe_equal(clahe, gray, clip, g.width, g.height, f);
  }
}

// A second frame of the same size and settings (reused LUTs and tables) gives the same
// result as a fresh object; a ROI of a larger image is treated as an isolated image
// (OpenCV's padding would read the parent's pixels beyond it: equal to OpenCV on a copy).
TEST(Clahe, ReuseAndRoiViews) {
  cv::Mat big;
  cv::cvtColor(test_image(700, 500), big, cv::COLOR_BGR2GRAY);
  const cv::Rect r(13, 7, 641, 481);
  const cv::Mat expected = opencv_clahe(big(r).clone(), 2, 8, 8);
  uwar::imgproc::Clahe clahe;
  for (int frame = 0; frame < 3; ++frame) {
    cv::Mat copy = big.clone(), roi = copy(r);
    clahe.apply(roi, 2, 8, 8);
    EXPECT_EQ(cv::norm(roi, expected, cv::NORM_INF), 0) << "frame " << frame;
    cv::Mat outside = copy.clone();
    big(r).copyTo(outside(r));
    EXPECT_EQ(cv::norm(outside, big, cv::NORM_INF), 0) << "wrote outside the ROI";
  }
}

TEST(Clahe, RefusesWhatOpenCVCannotDo) {
  uwar::imgproc::Clahe clahe;
  cv::Mat y(8, 8, CV_8UC1, cv::Scalar(3)), bgr(8, 8, CV_8UC3), empty(0, 0, CV_8UC1);
  EXPECT_THROW(clahe.apply(bgr, 2, 2, 2), uwar::Error);
  EXPECT_THROW(clahe.apply(y, 2, 0, 2), uwar::Error);  // OpenCV divides by zero (SIGFPE)
  EXPECT_THROW(clahe.apply(y, 2, 2, -1), uwar::Error);
  EXPECT_THROW(clahe.apply(y, 1e12, 1, 1), uwar::Error);  // bin limit beyond int
  EXPECT_NO_THROW(clahe.apply(empty, 2, 8, 8));           // nothing to do, as OpenCV
  EXPECT_NO_THROW(clahe.apply(y, 2, 256, 256));           // finer than the image: padded
}

// uwar::enhance::BilateralFilter (the filter of uwbilateral) against cv::bilateralFilter on
// 8-bit single-channel images: byte for byte, on random noise (every difference 0..255, any
// weight) and on smooth structured images (small differences: the filter's permute
// lookups), at widths that leave OpenCV's scalar tail columns (width % 8), images smaller
// than the window (borders reflected more than once), strided views, one filter object
// reused across all sizes and settings as the element reuses it.
namespace {

cv::Mat bilateral_input(cv::Size size, int kind, cv::RNG &rng) {
  cv::Mat img(size, CV_8U);
  if (kind == 0) {
    rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  } else {
    // Gradient, a disc and mild noise: mostly small differences, a few large ones.
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        const int dx = x - size.width / 2, dy = y - size.height / 3;
        const int disc = dx * dx + dy * dy < size.width * size.width / 9 ? 90 : 0;
        img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(40 + 2 * x + y + disc + rng.uniform(-3, 4));
      }
  }
  return img;
}

// Runs filter on a copy of img held in a strided buffer (step > cols, as a video plane);
// returns the filtered view and checks the bytes past each row were left alone.
cv::Mat bilateral_in_strided_view(uwar::imgproc::BilateralFilter &filter, const cv::Mat &img,
                                  double sigma_color, double sigma_space) {
  const int pad = 13;
  std::vector<uint8_t> buf((size_t) img.rows * (img.cols + pad), 0xA5);
  cv::Mat view(img.rows, img.cols, CV_8U, buf.data(), img.cols + pad);
  img.copyTo(view);
  filter.apply(view, sigma_color, sigma_space);
  for (int y = 0; y < img.rows; ++y)
    for (int x = img.cols; x < img.cols + pad; ++x)
      EXPECT_EQ(buf[(size_t) y * (img.cols + pad) + x], 0xA5) << "wrote past the row";
  return view.clone();
}

}  // namespace

TEST(Bilateral, SameAsOpenCVOnManySizesAndSigmas) {
  const cv::Size sizes[] = {{1, 1}, {2, 3}, {3, 1},   {1, 7},   {5, 5},    {7, 9},   {8, 8},   {9, 4},
                            {15, 2}, {16, 17}, {17, 13}, {31, 30}, {33, 40}, {64, 20}, {101, 77}, {257, 9}};
  const double colors[] = {0.5, 2, 20, 80, 255}, spaces[] = {0.5, 1, 4, 8, 20};
  uwar::imgproc::BilateralFilter filter;
  cv::RNG rng(12345);
  int compared = 0;
  for (bool avx512 : {true, false}) {  // both x86 kernels where the CPU has AVX-512
    filter.allow_avx512(avx512);
    for (double sc : colors)
      for (double ss : spaces)
        for (const cv::Size &size : sizes)
          for (int kind = 0; kind < 2; ++kind) {
            const cv::Mat img = bilateral_input(size, kind, rng);
            cv::Mat expected;
            cv::bilateralFilter(img, expected, -1, sc, ss, cv::BORDER_REFLECT_101);
            const cv::Mat got = bilateral_in_strided_view(filter, img, sc, ss);
            ASSERT_EQ(max_abs_diff(got, expected), 0) << "sigma-color " << sc << " sigma-space " << ss << ", "
                                                      << size << (kind ? " structured" : " noise")
                                                      << (avx512 ? "" : ", AVX-512 kernel off");
            ++compared;
          }
  }
  EXPECT_EQ(compared, 2 * 5 * 5 * 16 * 2);
}

// The element's range ends and its defaults, on a frame-like size; a large sigma-space (the
// maximum, 50: a 151 x 151 window) on small images; sigmas OpenCV treats as 1 (<= 0).
TEST(Bilateral, SameAsOpenCVAtTheRangeEnds) {
  struct Case {
    cv::Size size;
    double sc, ss;
  };
  const Case cases[] = {{{641, 481}, 2, 4},   {{641, 481}, 20, 3}, {{643, 97}, 255, 8}, {{200, 150}, 0.01, 3},
                        {{90, 70}, 30, 50},   {{7, 200}, 255, 50}, {{160, 3}, 10, 50},  {{33, 21}, 0, 0},
                        {{33, 21}, -1, 2}};
  uwar::imgproc::BilateralFilter filter;
  cv::RNG rng(99);
  for (const Case &c : cases)
    for (int kind = 0; kind < 2; ++kind)
      for (bool avx512 : {true, false}) {
        filter.allow_avx512(avx512);
        const cv::Mat img = bilateral_input(c.size, kind, rng);
        cv::Mat expected;
        cv::bilateralFilter(img, expected, -1, c.sc, c.ss, cv::BORDER_REFLECT_101);
        EXPECT_EQ(max_abs_diff(bilateral_in_strided_view(filter, img, c.sc, c.ss), expected), 0)
            << "sigma-color " << c.sc << " sigma-space " << c.ss << ", " << c.size << (avx512 ? "" : ", AVX-512 off");
      }
}

// A view inside a larger image is filtered as an image of its own (reflected at its own
// edges), as uwbilateral did with OpenCV on a copy of the frame: never reads outside it.
TEST(Bilateral, AViewIsFilteredOnItsOwn) {
  cv::RNG rng(3);
  cv::Mat big = bilateral_input({120, 90}, 1, rng);
  const cv::Rect roi(17, 11, 61, 43);
  cv::Mat expected;
  cv::bilateralFilter(big(roi).clone(), expected, -1, 20, 4, cv::BORDER_REFLECT_101);
  const cv::Mat outside = big.clone();
  cv::Mat view = big(roi);
  uwar::imgproc::BilateralFilter filter;
  filter.apply(view, 20, 4);
  EXPECT_EQ(max_abs_diff(view, expected), 0);
  outside(roi).copyTo(big(roi));
  EXPECT_EQ(max_abs_diff(big, outside), 0) << "changed pixels outside the view";
}

// ---------------------------------------------------------- GaussianBlur (lib) against OpenCV

namespace {

// The sigmas of the elements' range (0, 50]: tiny ones whose kernel is the identity, the
// defaults (0.4 uwgaussian, 2.8 uwdeblur), and large kernels, longer than the images.
const double kBlurSigmas[] = {0.1, 0.17, 0.25, 0.4, 0.6, 1.0, 1.5, 2.5, 2.8, 4.2, 7.3, 12.5, 20.0, 33.0, 50.0};

// Image kinds: uniform noise, black/white noise and all white (the largest sums), edges
// and gradients.
cv::Mat blur_input(cv::Size size, int kind, cv::RNG &rng) {
  cv::Mat m(size, CV_8UC1);
  switch (kind) {
    case 0: rng.fill(m, cv::RNG::UNIFORM, 0, 256); break;
    case 1:
      rng.fill(m, cv::RNG::UNIFORM, 0, 2);
      m *= 255;
      break;
    case 2: m.setTo(255); break;
    default:
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x)
          m.at<uint8_t>(y, x) = (uint8_t) ((x * 7 + y * 3) % 256 < 128 ? (x * 255) / std::max(1, m.cols - 1) : 250 - y % 200);
  }
  return m;
}

cv::Mat opencv_gaussian(const cv::Mat &src, double sigma) {
  cv::Mat out;
  cv::GaussianBlur(src, out, cv::Size(), sigma, sigma, cv::BORDER_REFLECT_101);
  return out;
}

}  // namespace

// In place on a view with a padded step (as over a GStreamer plane), in place on a
// continuous Mat, and into another Mat: always OpenCV's output, bit for bit, and the
// view's padding untouched.
TEST(GaussianBlur, SameAsOpenCVAtEverySizeAndSigma) {
  const cv::Size sizes[] = {{1, 1},  {1, 9},   {9, 1},    {2, 3},  {5, 4},   {15, 17}, {16, 16},
                            {17, 33}, {64, 48}, {101, 7}, {7, 101}, {333, 45}, {641, 31}};
  cv::RNG rng(2024);
  uwar::imgproc::GaussianBlur blur;  // one object throughout: sizes and sigmas change
  int compared = 0;
  for (double sigma : kBlurSigmas)
    for (const cv::Size &size : sizes)
      for (int kind = 0; kind < 4; ++kind) {
        const cv::Mat in = blur_input(size, kind, rng);
        const cv::Mat expected = opencv_gaussian(in, sigma);
        const std::string what = "sigma " + std::to_string(sigma) + " " + std::to_string(size.width) + "x" +
                                 std::to_string(size.height) + " kind " + std::to_string(kind);
        // A plain header over a larger buffer: step > cols, rows padded below.
        cv::Mat buffer(size.height + 3, size.width + 13, CV_8UC1);
        rng.fill(buffer, cv::RNG::UNIFORM, 0, 256);
        cv::Mat view(size.height, size.width, CV_8UC1, buffer.data, buffer.step);
        in.copyTo(view);
        const cv::Mat before = buffer.clone();
        blur.apply(view, sigma);
        ASSERT_EQ(max_abs_diff(view, expected), 0) << what << " in place, padded step";
        cv::Mat outside = cv::Mat::ones(buffer.size(), CV_8UC1);
        outside(cv::Rect(0, 0, size.width, size.height)).setTo(0);
        ASSERT_EQ(cv::norm(buffer, before, cv::NORM_INF, outside), 0) << what << " wrote outside the view";

        cv::Mat continuous = in.clone();
        blur.apply(continuous, sigma);
        ASSERT_EQ(max_abs_diff(continuous, expected), 0) << what << " in place";

        cv::Mat out;
        blur.apply(in, out, sigma);
        ASSERT_EQ(max_abs_diff(out, expected), 0) << what << " into another Mat";
        ++compared;
      }
  EXPECT_EQ(compared, 15 * 13 * 4);
}

// Full frames at the elements' defaults and a few others, on a real-looking image (odd
// size, a padded step), through uwar::enhance::gaussian.
TEST(GaussianBlur, SameAsOpenCVOnFrames) {
  const cv::Mat img = test_image();
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  uwar::imgproc::GaussianBlur blur;
  cv::Mat buffer(gray.rows, gray.cols + 63, CV_8UC1, cv::Scalar(0));
  cv::Mat view(gray.rows, gray.cols, CV_8UC1, buffer.data, buffer.step);
  for (double sigma : {0.4, 1.0, 2.5, 2.8, 7.3, 50.0}) {
    for (int frame = 0; frame < 2; ++frame) {  // the second reuses the buffers
      gray.copyTo(view);
      uwar::enhance::gaussian(view, sigma, blur);
      EXPECT_EQ(max_abs_diff(view, opencv_gaussian(gray, sigma)), 0) << "sigma " << sigma;
    }
  }
  gray.copyTo(view);
  uwar::enhance::gaussian(view, 0.0, blur);
  EXPECT_EQ(max_abs_diff(view, gray), 0) << "sigma 0 is the identity";
}

// unsharp() through GaussianBlur: exactly what it computed with cv::GaussianBlur before.
TEST(GaussianBlur, UnsharpAsWithOpenCVsBlur) {
  const cv::Mat img = test_image();
  cv::Mat gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  uwar::imgproc::GaussianBlur blur;
  cv::Mat blurred, buffer(gray.rows, gray.cols + 17, CV_8UC1);
  cv::Mat view(gray.rows, gray.cols, CV_8UC1, buffer.data, buffer.step);
  for (double sigma : {0.4, 1.0, 2.8, 7.3})
    for (double weight : {0.5, 1.9, 4.0}) {
      gray.copyTo(view);
      uwar::enhance::unsharp(view, sigma, weight, blur, blurred);
      cv::Mat expected, b;
      cv::GaussianBlur(gray, b, cv::Size(), sigma, sigma, cv::BORDER_REFLECT_101);
      cv::addWeighted(gray, 1.0 + weight, b, -weight, 0.0, expected);
      EXPECT_EQ(max_abs_diff(view, expected), 0) << "sigma " << sigma << " weight " << weight;
    }
}

#if !UWAR_IMGPROC_REFERENCE
// The kernel is OpenCV's: symmetric, summing to 256, its size cvRound(6 sigma + 1) | 1.
TEST(GaussianBlur, FixedPointKernel) {
  for (double sigma : kBlurSigmas) {
    const int n = cvRound(sigma * 6 + 1) | 1;
    const std::vector<int> k = uwar::imgproc::GaussianBlur::fixed_kernel(n, sigma);
    ASSERT_EQ((int) k.size(), n);
    EXPECT_EQ(std::accumulate(k.begin(), k.end(), 0), 256) << sigma;
    for (int i = 0; i < n; ++i) EXPECT_EQ(k[i], k[n - 1 - i]) << sigma;
  }
  EXPECT_EQ(uwar::imgproc::GaussianBlur::fixed_kernel(3, 0.4), (std::vector<int>{10, 236, 10}));
}
#else
TEST(GaussianBlur, FixedPointKernel) {
  GTEST_SKIP() << "conformance with OpenCV 4.6's fixed-point kernel: the fast imgproc build only";
}
#endif
