

// The decode -> enhance -> detect -> pose -> overlay chain as users launch it: every element
// takes every format the detectors take (no videoconvert needed), uwpose says when it has
// nothing to pose, the detectors' id filter and ROI params, the messages' detection time,
// quaternion and board name, and overlay text that grows with the frame.
#include <cmath>
#include <cstdio>
#include <unistd.h>
#include <map>
#include <set>

#include <gst/video/video.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/uwarmeta.h"

namespace {

const char *kDetectorFormats[] = {"GRAY8", "I420", "YV12", "NV12", "NV21", "Y42B", "Y444",
                                  "BGR", "RGB", "BGRx", "RGBx", "xRGB", "xBGR", "BGRA", "RGBA"};
const char *kColourEnhancers[] = {"uwwb", "uwmbwb", "uwfusion", "uwbcp"};
const char *kDetectors[] = {"arucodetect", "aruco3detect", "uwaruco", "apriltagdetect"};

// The baiae board (DICT_6X6_50, ids 0-8, all 9 found) seen from the front, 640x480, 2 frames.
const char *kScene = "uwscenesrc num-buffers=2 target=baiae path=approach environment=env1 turbidity=0 particles=0 "
                     "! video/x-raw,width=640,height=480";
const int kW = 640, kH = 480;

// Copies plane 0 .. n of the buffer as a video frame of `format`, for comparisons.
cv::Mat to_bgr(GstBuffer *buf, const std::string &format, int w, int h) {
  GstVideoInfo in, out;
  gst_video_info_set_format(&in, gst_video_format_from_string(format.c_str()), w, h);
  gst_video_info_set_format(&out, GST_VIDEO_FORMAT_BGR, w, h);
  GstVideoFrame src, dst;
  GstBuffer *obuf = gst_buffer_new_allocate(nullptr, GST_VIDEO_INFO_SIZE(&out), nullptr);
  EXPECT_TRUE(gst_video_frame_map(&src, &in, buf, GST_MAP_READ));
  EXPECT_TRUE(gst_video_frame_map(&dst, &out, obuf, GST_MAP_WRITE));
  GstVideoConverter *conv = gst_video_converter_new(&in, &out, nullptr);
  gst_video_converter_frame(conv, &src, &dst);
  gst_video_converter_free(conv);
  cv::Mat m = cv::Mat(h, w, CV_8UC3, GST_VIDEO_FRAME_PLANE_DATA(&dst, 0), GST_VIDEO_FRAME_PLANE_STRIDE(&dst, 0)).clone();
  gst_video_frame_unmap(&src);
  gst_video_frame_unmap(&dst);
  gst_buffer_unref(obuf);
  return m;
}

std::string caps_format_of(const std::string &description) {
  GError *err = nullptr;
  GstElement *p = gst_parse_launch((description + " ! fakesink name=out").c_str(), &err);
  EXPECT_TRUE(p) << (err ? err->message : "");
  if (!p) return "";
  GstElement *out = gst_bin_get_by_name(GST_BIN(p), "out");
  gst_element_set_state(p, GST_STATE_PAUSED);
  gst_element_get_state(p, nullptr, nullptr, 30 * GST_SECOND);
  GstPad *pad = gst_element_get_static_pad(out, "sink");
  GstCaps *caps = gst_pad_get_current_caps(pad);
  std::string f = caps ? gst_structure_get_string(gst_caps_get_structure(caps, 0), "format") : "";
  if (caps) gst_caps_unref(caps);
  gst_object_unref(pad);
  gst_object_unref(out);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  return f;
}

}  // namespace

// decode -> enhance -> detect -> pose -> overlay in each detector format: no element in the
// chain refuses it, none converts (the overlay's output is still in that format), markers found.
TEST(Chain, EveryEnhancerDetectorPoseAndOverlayTakeEveryDetectorFormat) {
  for (const char *format : kDetectorFormats) {
    for (const char *enh : {"uwclahe", "uwwb", "uwmbwb", "uwfusion", "uwbcp"}) {
      const std::string chain = std::string(kScene) + " ! videoconvert ! video/x-raw,format=" + format + " ! " + enh +
                                " ! uwaruco ! uwpose approximate-fov=60 board=baiae ! uwoverlay";
      uwtest::RunResult r = uwtest::run_launch(chain + " ! appsink name=sink");
      ASSERT_EQ(r.error, "") << format << " " << enh;
      ASSERT_EQ(r.buffers.size(), 2u) << format << " " << enh;
      EXPECT_EQ(uwtest::markers_of(r.buffers[1]).size(), 9u) << format << " " << enh;
      EXPECT_EQ(caps_format_of(chain), format) << enh;
    }
  }
}

// The clip of the issue: 4:2:2 H.264 (and 4:4:4), decoded by decodebin, straight into the chain.
TEST(Chain, H264In422And444DecodesIntoTheChainWithoutVideoconvert) {
  for (const char *format : {"Y42B", "Y444"}) {
    char path[] = "/tmp/uwchain-XXXXXX.mp4";
    const int fd = mkstemps(path, 4);
    ASSERT_GE(fd, 0);
    close(fd);
    uwtest::RunResult enc = uwtest::run_launch(std::string(kScene) + " ! videoconvert ! video/x-raw,format=" + format +
                                               " ! x264enc speed-preset=ultrafast ! mp4mux ! filesink location=" + path);
    ASSERT_EQ(enc.error, "") << format;
    const std::string chain = std::string("filesrc location=") + path +
                              " ! decodebin ! uwclahe ! uwaruco ! uwpose approximate-fov=60 board=baiae post-messages=true"
                              " ! uwoverlay";
    EXPECT_EQ(caps_format_of(chain), format);
    uwtest::RunResult r = uwtest::run_launch(chain + " ! appsink name=sink");
    EXPECT_EQ(r.error, "") << format;
    ASSERT_EQ(r.buffers.size(), 2u) << format;
    EXPECT_EQ(uwtest::markers_of(r.buffers[1]).size(), 9u) << format;
    std::remove(path);
  }
}

// The overlay draws in the frame's own format: the green outlines appear in every format,
// in luma and (where there is chroma) in colour, about as many pixels as on BGR.
TEST(Chain, OverlayDrawsOutlinesInEveryFormat) {
  auto green_pixels = [](const cv::Mat &before, const cv::Mat &after) {
    int n = 0;
    for (int y = 0; y < after.rows; ++y)
      for (int x = 0; x < after.cols; ++x) {
        const cv::Vec3b a = after.at<cv::Vec3b>(y, x), b = before.at<cv::Vec3b>(y, x);
        if (a[1] > a[0] + 60 && a[1] > a[2] + 60 && cv::norm(a, b, cv::NORM_L1) > 60) ++n;
      }
    return n;
  };
  auto changed_luma = [](const cv::Mat &before, const cv::Mat &after) {
    cv::Mat gb, ga, d;
    cv::cvtColor(before, gb, cv::COLOR_BGR2GRAY);
    cv::cvtColor(after, ga, cv::COLOR_BGR2GRAY);
    cv::absdiff(ga, gb, d);
    return cv::countNonZero(d > 40);
  };
  std::map<std::string, int> green, luma;
  for (const char *format : kDetectorFormats) {
    uwtest::RunResult plain = uwtest::run_launch(std::string(kScene) + " ! videoconvert ! video/x-raw,format=" + format +
                                                 " ! uwaruco ! appsink name=sink");
    uwtest::RunResult drawn = uwtest::run_launch(std::string(kScene) + " ! videoconvert ! video/x-raw,format=" + format +
                                                 " ! uwaruco ! uwoverlay show-axes=false show-model=false ! appsink name=sink");
    ASSERT_EQ(plain.error, "") << format;
    ASSERT_EQ(drawn.error, "") << format;
    ASSERT_EQ(drawn.buffers.size(), 2u);
    const cv::Mat b = to_bgr(plain.buffers[1], format, kW, kH), a = to_bgr(drawn.buffers[1], format, kW, kH);
    green[format] = green_pixels(b, a);
    luma[format] = changed_luma(b, a);
  }
  for (const char *format : kDetectorFormats) {
    EXPECT_GE(luma[format], luma["BGR"] / 2) << format << ": outline pixels changed in luma";
    if (std::string(format) != "GRAY8") {
      EXPECT_GE(green[format], green["BGR"] / 3) << format << ": green outline pixels (BGR has " << green["BGR"] << ")";
    }
  }
  EXPECT_GT(green["BGR"], 300);
  EXPECT_EQ(green["GRAY8"], 0);  // grey stays grey
}

// A colour enhancer on GRAY8, Y42B and Y444 runs its RGB algorithm: the output equals, bit
// for bit (GRAY8: to a level), converting to RGB with videoconvert, enhancing, and converting
// back. And it changes the image (not a passthrough).
TEST(Chain, ColourEnhancersOnGray8And422And444EqualConvertingToRgbAroundThem) {
  for (const char *enh : kColourEnhancers) {
    for (const char *format : {"GRAY8", "Y42B", "Y444"}) {
      const std::string head = std::string(kScene) + " ! videoconvert ! video/x-raw,format=" + format;
      uwtest::RunResult direct = uwtest::run_launch(head + " ! " + enh + " ! appsink name=sink");
      uwtest::RunResult around = uwtest::run_launch(head + " ! videoconvert ! video/x-raw,format=RGB ! " + enh +
                                                    " ! videoconvert ! video/x-raw,format=" + format + " ! appsink name=sink");
      uwtest::RunResult none = uwtest::run_launch(head + " ! appsink name=sink");
      ASSERT_EQ(direct.error, "") << enh << " " << format;
      ASSERT_EQ(around.error, "") << enh << " " << format;
      ASSERT_EQ(direct.buffers.size(), 2u);
      const cv::Mat d = to_bgr(direct.buffers[1], format, kW, kH), a = to_bgr(around.buffers[1], format, kW, kH),
                    o = to_bgr(none.buffers[1], format, kW, kH);
      EXPECT_LE(cv::norm(d, a, cv::NORM_INF), std::string(format) == "GRAY8" ? 1 : 0) << enh << " " << format;
      EXPECT_GT(cv::norm(d, o, cv::NORM_L1) / d.total(), 0.5) << enh << " left " << format << " unchanged";
    }
  }
}

// Status and labels are readable on big frames: the text's height grows with the frame's.
TEST(Chain, OverlayTextGrowsWithTheFrameHeight) {
  std::map<int, int> text_height;
  for (int h : {480, 720, 1440, 2160}) {
    const int w = h * 16 / 9;
    uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=1 pattern=black ! video/x-raw,format=GRAY8,width=" +
                                             std::to_string(w) + ",height=" + std::to_string(h) +
                                             " ! uwoverlay show-status=true ! appsink name=sink");
    ASSERT_EQ(r.error, "") << h;
    ASSERT_EQ(r.buffers.size(), 1u);
    GstMapInfo map;
    gst_buffer_map(r.buffers[0], &map, GST_MAP_READ);
    const cv::Mat y(h, w, CV_8UC1, map.data, GST_ROUND_UP_4(w));
    const cv::Rect box = cv::boundingRect(y > 100);  // the white status text on black
    gst_buffer_unmap(r.buffers[0], &map);
    text_height[h] = box.height;
  }
  EXPECT_GT(text_height[720], 6);
  EXPECT_EQ(text_height[480], text_height[720]);  // not smaller than its 720p size
  EXPECT_NEAR(text_height[1440], 2.0 * text_height[720], 0.25 * text_height[720]);
  EXPECT_NEAR(text_height[2160], 3.0 * text_height[720], 0.35 * text_height[720]);
}

// Y42B chroma is half width, full height: the outline's colour lands on the outline, not
// stretched (the chroma pixels changed lie where the luma changed).
TEST(Chain, OverlayOn422PutsColourWhereTheLumaChanged) {
  // env4 holds the board at ~2.2 m, where the drawn outlines, not large marker interiors whose
  // antialiased chroma spreads past untouched luma, make the change (env1 now starts at 1.6 m).
  const std::string scene = std::string(kScene).replace(std::string(kScene).find("environment=env1"), 16, "environment=env4");
  uwtest::RunResult plain = uwtest::run_launch(scene + " ! videoconvert ! video/x-raw,format=Y42B ! uwaruco ! appsink name=sink");
  uwtest::RunResult drawn = uwtest::run_launch(scene +
      " ! videoconvert ! video/x-raw,format=Y42B ! uwaruco ! uwoverlay show-axes=false show-model=false ! appsink name=sink");
  ASSERT_EQ(drawn.error, "");
  ASSERT_EQ(drawn.buffers.size(), 2u);
  GstVideoInfo info;
  gst_video_info_set_format(&info, GST_VIDEO_FORMAT_Y42B, kW, kH);
  GstVideoFrame a, b;
  ASSERT_TRUE(gst_video_frame_map(&a, &info, drawn.buffers[1], GST_MAP_READ));
  ASSERT_TRUE(gst_video_frame_map(&b, &info, plain.buffers[1], GST_MAP_READ));
  int chroma_changed = 0, on_luma = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW / 2; ++x) {
      const int du = std::abs(((uint8_t *) GST_VIDEO_FRAME_COMP_DATA(&a, 1))[y * GST_VIDEO_FRAME_COMP_STRIDE(&a, 1) + x] -
                              ((uint8_t *) GST_VIDEO_FRAME_COMP_DATA(&b, 1))[y * GST_VIDEO_FRAME_COMP_STRIDE(&b, 1) + x]);
      if (du < 20) continue;
      ++chroma_changed;
      bool luma = false;
      for (int dx = 0; dx < 2; ++dx) {
        const int off = y * GST_VIDEO_FRAME_COMP_STRIDE(&a, 0) + 2 * x + dx;
        luma |= std::abs(((uint8_t *) GST_VIDEO_FRAME_COMP_DATA(&a, 0))[off] - ((uint8_t *) GST_VIDEO_FRAME_COMP_DATA(&b, 0))[off]) > 10;
      }
      on_luma += luma;
    }
  gst_video_frame_unmap(&a);
  gst_video_frame_unmap(&b);
  EXPECT_GT(chroma_changed, 200);
  // Anti-aliased chroma edges reach a little past the luma's; a chroma plane drawn at the wrong
  // vertical scale (4:2:0's) would put most of its changes where the luma is untouched.
  EXPECT_GE(on_luma, chroma_changed * 8 / 10) << on_luma << " of " << chroma_changed;
}

// No detector upstream, or an element that drops the meta (videocrop): one warning saying
// why, and with post-messages one (empty) message per frame all the same.
TEST(Chain, PoseWithoutMarkerMetaWarnsOnceAndStillPostsEveryFrame) {
  for (const std::string &src : {std::string("videotestsrc num-buffers=5 ! video/x-raw,width=320,height=240"),
                                std::string(kScene).replace(std::string(kScene).find("num-buffers=2"), 13, "num-buffers=5") +
                                    " ! uwaruco ! videocrop left=8"}) {
    uwtest::RunResult r = uwtest::run_launch(src + " ! uwpose approximate-fov=60 post-messages=true ! appsink name=sink");
    ASSERT_EQ(r.error, "") << src;
    int no_meta = 0;
    for (const auto &w : r.warnings) no_meta += w.find("no marker metadata") != std::string::npos;
    EXPECT_EQ(no_meta, 1) << src;
    std::vector<GstStructure *> msgs;
    for (auto *s : r.messages)
      if (gst_structure_has_name(s, "uw-markers")) msgs.push_back(s);
    ASSERT_EQ(msgs.size(), 5u) << src;
    for (size_t i = 0; i < msgs.size(); ++i) {
      guint64 frame = 99;
      gint w = 0;
      EXPECT_TRUE(gst_structure_get_uint64(msgs[i], "frame", &frame));
      EXPECT_EQ(frame, i);
      EXPECT_TRUE(gst_structure_get_int(msgs[i], "width", &w));
      EXPECT_GE(w, 300);
      EXPECT_EQ(gst_value_list_get_size(gst_structure_get_value(msgs[i], "markers")), 0u);
      EXPECT_EQ(gst_value_list_get_size(gst_structure_get_value(msgs[i], "boards")), 0u);
    }
  }
  // With a detector right before it, no such warning.
  uwtest::RunResult ok = uwtest::run_launch(std::string(kScene) + " ! uwaruco ! uwpose approximate-fov=60 ! appsink name=sink");
  ASSERT_EQ(ok.error, "");
  for (const auto &w : ok.warnings) EXPECT_EQ(w.find("no marker metadata"), std::string::npos) << w;
}

namespace {
// Quads events a detector sends upstream, caught on the element before it.
GstPadProbeReturn on_quads(GstPad *, GstPadProbeInfo *info, gpointer data) {
  GstEvent *ev = GST_PAD_PROBE_INFO_EVENT(info);
  GArray *q = g_array_new(FALSE, FALSE, sizeof(float));
  if (uw_marker_quads_event_parse(ev, nullptr, nullptr, q)) static_cast<std::vector<int> *>(data)->push_back(q->len / 8);
  g_array_unref(q);
  return GST_PAD_PROBE_OK;
}
}  // namespace

// ids="0-3,7": the other markers of the 3x3 board are gone from the meta, the message and
// the upstream quads event, on every detector.
TEST(Chain, IdsFilterDropsOtherMarkersFromMetaMessageAndQuadsEvent) {
  for (const char *det : kDetectors) {
    // aruco3detect finds none of uwscenesrc's markers (noted in the report of #14): its
    // filter is checked on a drawn board below.
    if (std::string(det) == "aruco3detect") continue;
    const std::string dict = std::string(det) == "apriltagdetect" ? " dictionary=DICT_6X6_50" : "";
    for (const std::string &ids : {std::string(""), std::string("0-3,7")}) {
      const std::string desc = std::string(kScene) + " ! identity name=before ! " + det + dict +
                               (ids.empty() ? "" : " ids=" + ids) + " post-messages=true ! fakesink";
      GError *err = nullptr;
      // The quads events, counted on the element upstream: run the pipeline by hand for the probe.
      GstElement *p = gst_parse_launch((desc).c_str(), &err);
      ASSERT_TRUE(p) << (err ? err->message : "");
      GstElement *before = gst_bin_get_by_name(GST_BIN(p), "before");
      GstPad *pad = gst_element_get_static_pad(before, "src");
      std::vector<int> quads;
      gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_EVENT_UPSTREAM, on_quads, &quads, nullptr);
      ASSERT_NE(gst_element_set_state(p, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE) << desc;
      GstBus *bus = gst_element_get_bus(p);
      std::vector<int> message_counts;
      std::set<int> meta_ids;
      for (bool done = false; !done;) {
        GstMessage *m = gst_bus_timed_pop(bus, 30 * GST_SECOND);
        ASSERT_TRUE(m);
        if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_EOS || GST_MESSAGE_TYPE(m) == GST_MESSAGE_ERROR) done = true;
        EXPECT_NE(GST_MESSAGE_TYPE(m), GST_MESSAGE_ERROR) << det;
        const GstStructure *s = gst_message_get_structure(m);
        if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_ELEMENT && s && gst_structure_has_name(s, "uw-markers")) {
          const GValue *list = gst_structure_get_value(s, "markers");
          message_counts.push_back(gst_value_list_get_size(list));
          for (guint k = 0; k < gst_value_list_get_size(list); ++k) {
            gint id = -1;
            gst_structure_get_int(gst_value_get_structure(gst_value_list_get_value(list, k)), "id", &id);
            meta_ids.insert(id);
          }
        }
        gst_message_unref(m);
      }
      gst_element_set_state(p, GST_STATE_NULL);
      gst_object_unref(bus);
      gst_object_unref(pad);
      gst_object_unref(before);
      gst_object_unref(p);
      ASSERT_EQ(message_counts.size(), 2u) << det;
      ASSERT_EQ(quads.size(), 2u) << det;
      EXPECT_EQ(quads, message_counts) << det << " ids='" << ids << "'";
      if (ids.empty()) {
        EXPECT_EQ(meta_ids, (std::set<int>{0, 1, 2, 3, 4, 5, 6, 7, 8})) << det;
      } else {
        EXPECT_EQ(meta_ids, (std::set<int>{0, 1, 2, 3, 7})) << det;
      }
    }
    // And the meta itself.
    uwtest::RunResult r = uwtest::run_launch(std::string(kScene) + " ! " + det + dict + " ids=8 ! appsink name=sink");
    ASSERT_EQ(r.error, "");
    ASSERT_EQ(r.buffers.size(), 2u);
    const auto found = uwtest::markers_of(r.buffers[1]);
    ASSERT_EQ(found.size(), 1u) << det;
    EXPECT_EQ(found[0].id, 8);
  }
}

// The same filter on aruco3detect, on a board drawn with OpenCV (ids 0-3, 120 px).
TEST(Chain, IdsFilterWorksOnAruco3Detect) {
  cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 110, 70));
  auto dict = uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50);
  for (int i = 0; i < 4; ++i) {
    cv::Mat m;
    uwar::detect::cvaruco::draw_marker(*dict, i, 120, m);
    const int x = 60 + (i % 2) * 300, y = 20 + (i / 2) * 230;
    cv::rectangle(img, cv::Rect(x - 30, y - 30, 180, 180), cv::Scalar(255, 255, 255), cv::FILLED);
    cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
    m.copyTo(img(cv::Rect(x, y, 120, 120)));
  }
  for (const std::string &ids : {std::string(""), std::string("1-2")}) {
    uwtest::RunResult r = uwtest::run_on_image(img, "I420", "aruco3detect" + (ids.empty() ? "" : " ids=" + ids));
    ASSERT_EQ(r.error, "");
    std::set<int> got;
    for (const auto &f : uwtest::markers_of(r.buffers[0])) got.insert(f.id);
    const std::set<int> want = ids.empty() ? std::set<int>{0, 1, 2, 3} : std::set<int>{1, 2};
    EXPECT_EQ(got, want) << "ids='" << ids << "'";
  }
}

// A malformed filter stops the element at start (READY -> PAUSED fails), saying what is wrong.
TEST(Chain, MalformedIdsFailToStartWithTheirProblem) {
  for (const char *det : kDetectors) {
    GError *err = nullptr;
    GstElement *p = gst_parse_launch((std::string("videotestsrc num-buffers=1 ! ") + det + " ids=\"3-1\" ! fakesink").c_str(), &err);
    ASSERT_TRUE(p);
    EXPECT_EQ(gst_element_set_state(p, GST_STATE_PAUSED), GST_STATE_CHANGE_FAILURE) << det;
    GstBus *bus = gst_element_get_bus(p);
    GstMessage *m = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
    ASSERT_TRUE(m) << det;
    GError *e = nullptr;
    gst_message_parse_error(m, &e, nullptr);
    EXPECT_TRUE(g_error_matches(e, GST_RESOURCE_ERROR, GST_RESOURCE_ERROR_SETTINGS)) << e->message;
    EXPECT_NE(std::string(e->message).find("'3-1' runs backwards"), std::string::npos) << e->message;
    g_error_free(e);
    gst_message_unref(m);
    gst_object_unref(bus);
    gst_element_set_state(p, GST_STATE_NULL);
    gst_object_unref(p);
  }
}

// roi-meta=true: one ROI per marker carrying the whole detection as its "uw-marker" param;
// ROI ids unique on the buffer, also with two detectors in a row.
TEST(Chain, RoiMetasCarryTheMarkerAndUniqueIds) {
  uwtest::RunResult r = uwtest::run_launch(std::string(kScene) +
      " ! uwaruco roi-meta=true ! arucodetect roi-meta=true ! appsink name=sink");
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 2u);
  GstBuffer *buf = r.buffers[1];
  UwMarkerMeta *a = uw_buffer_get_marker_meta(buf, "uwaruco"), *b = uw_buffer_get_marker_meta(buf, "arucodetect");
  ASSERT_TRUE(a && b);
  std::vector<UwMarker *> markers;
  for (guint i = 0; i < a->markers->len; ++i) markers.push_back(uw_marker_meta_get_marker(a, i));
  for (guint i = 0; i < b->markers->len; ++i) markers.push_back(uw_marker_meta_get_marker(b, i));
  ASSERT_EQ(markers.size(), 18u);
  std::set<gint> roi_ids;
  gpointer iter = nullptr;
  size_t k = 0;
  while (GstMeta *m = gst_buffer_iterate_meta_filtered(buf, &iter, GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE)) {
    auto *roi = (GstVideoRegionOfInterestMeta *) m;
    ASSERT_LT(k, markers.size());
    const UwMarker *mk = markers[k++];  // ROIs are added in marker order, detector by detector
    EXPECT_TRUE(roi_ids.insert(roi->id).second) << "ROI id " << roi->id << " twice";
    GstStructure *s = gst_video_region_of_interest_meta_get_param(roi, "uw-marker");
    ASSERT_TRUE(s);
    gint id = -1, hamming = -1;
    gdouble conf = -1;
    EXPECT_TRUE(gst_structure_get_int(s, "id", &id));
    EXPECT_TRUE(gst_structure_get_int(s, "hamming", &hamming));
    EXPECT_TRUE(gst_structure_get_double(s, "confidence", &conf));
    EXPECT_EQ(id, mk->id);
    EXPECT_EQ(hamming, mk->hamming);
    EXPECT_FLOAT_EQ((float) conf, mk->confidence);
    EXPECT_STREQ(gst_structure_get_string(s, "family"), "DICT_6X6_50");
    const GValue *c = gst_structure_get_value(s, "corners");
    ASSERT_TRUE(c && GST_VALUE_HOLDS_ARRAY(c));
    ASSERT_EQ(gst_value_array_get_size(c), 8u);
    for (guint j = 0; j < 8; ++j) EXPECT_FLOAT_EQ((float) g_value_get_double(gst_value_array_get_value(c, j)), mk->corners[j]);
    // the rectangle holds the corners
    for (int j = 0; j < 4; ++j) {
      EXPECT_GE(mk->corners[2 * j], (float) roi->x - 1);
      EXPECT_LE(mk->corners[2 * j], (float) (roi->x + roi->w));
    }
  }
  EXPECT_EQ(k, markers.size());
}

// The messages: the detector's carries its detection time (the meta's); uwpose's adds each
// pose as a unit quaternion equal to the rotation of rvec, and the board's name.
TEST(Chain, MessagesCarryDetectTimeQuaternionAndBoardName) {
  uwtest::RunResult r = uwtest::run_launch(std::string(kScene) +
      " ! uwaruco post-messages=true ! uwpose approximate-fov=60 board=baiae post-messages=true ! appsink name=sink");
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 2u);
  std::vector<GstStructure *> det, pose;
  for (auto *s : r.messages)
    if (gst_structure_has_name(s, "uw-markers")) (gst_structure_has_field(s, "boards") ? pose : det).push_back(s);
  ASSERT_EQ(det.size(), 2u);
  ASSERT_EQ(pose.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    guint64 t = 0;
    EXPECT_TRUE(gst_structure_get_uint64(det[i], "detect-time-us", &t));
    EXPECT_EQ(t, uw_buffer_get_marker_meta(r.buffers[i], nullptr)->detect_time_us);
    EXPECT_GT(t, 0u);
  }
  auto check_quaternion = [](const GstStructure *s, const char *what) {
    const GValue *rv = gst_structure_get_value(s, "rvec"), *q = gst_structure_get_value(s, "quaternion");
    ASSERT_TRUE(rv && q) << what;
    ASSERT_EQ(gst_value_array_get_size(q), 4u);
    cv::Vec3d r;
    for (int k = 0; k < 3; ++k) r[k] = g_value_get_double(gst_value_array_get_value(rv, k));
    double x = g_value_get_double(gst_value_array_get_value(q, 0)), y = g_value_get_double(gst_value_array_get_value(q, 1)),
           z = g_value_get_double(gst_value_array_get_value(q, 2)), w = g_value_get_double(gst_value_array_get_value(q, 3));
    EXPECT_NEAR(x * x + y * y + z * z + w * w, 1.0, 1e-9) << what;
    // The quaternion's rotation matrix equals Rodrigues(rvec).
    cv::Matx33d R;
    cv::Rodrigues(r, R);
    const cv::Matx33d Q(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y));
    EXPECT_LT(cv::norm(R - Q, cv::NORM_INF), 1e-9) << what;
  };
  const GValue *boards = gst_structure_get_value(pose[1], "boards");
  ASSERT_EQ(gst_value_list_get_size(boards), 1u);
  const GstStructure *board = gst_value_get_structure(gst_value_list_get_value(boards, 0));
  EXPECT_STREQ(gst_structure_get_string(board, "name"), "baiae");
  check_quaternion(board, "board");
  const GValue *markers = gst_structure_get_value(pose[1], "markers");
  ASSERT_EQ(gst_value_list_get_size(markers), 9u);
  for (guint k = 0; k < gst_value_list_get_size(markers); ++k)
    check_quaternion(gst_value_get_structure(gst_value_list_get_value(markers, k)), "marker");
}
