// Detector elements on real photos (../shared/data/markers) and on the negatives
// (../shared/data/underwater), formats, strides, tee, messages and bad input.
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include <dirent.h>
#include <gst/app/gstappsrc.h>
#include <gst/video/video.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/uwarmeta.h"

using uwtest::Found;

namespace {

struct Truth {
  int id;
  float corners[8];
};

// ground_truth.json is small and regular; read it with OpenCV's JSON FileStorage.
std::vector<Truth> ground_truth(const std::string &image, double *tol = nullptr) {
  cv::FileStorage fs(uwtest::data_path("markers/opencv/ground_truth.json"), cv::FileStorage::READ);
  std::vector<Truth> out;
  cv::FileNode n = fs[image];
  if (tol) *tol = (double) n["tol_px"];
  for (const auto &m : n["markers"]) {
    Truth t;
    t.id = (int) m["id"];
    int k = 0;
    for (const auto &c : m["corners"]) {
      t.corners[k++] = (float) (double) c[0];
      t.corners[k++] = (float) (double) c[1];
    }
    out.push_back(t);
  }
  return out;
}

// Largest coordinate difference over the four corners: OpenCV's own test
// (test_aruco_tutorial.cpp) checks each x and y against the gold corners with EXPECT_NEAR.
double max_corner_error(const float *a, const float *b) {
  double e = 0;
  for (int k = 0; k < 8; ++k) e = std::max(e, (double) std::fabs(a[k] - b[k]));
  return e;
}

// Every truth marker found once with its corners within tol, nothing else.
void expect_matches(const std::vector<Found> &found, const std::vector<Truth> &truth, double tol,
                    const std::string &what) {
  std::map<int, const Truth *> by_id;
  for (const auto &t : truth) by_id[t.id] = &t;
  std::set<int> seen;
  for (const auto &f : found) {
    auto it = by_id.find(f.id);
    ASSERT_NE(it, by_id.end()) << what << ": reported id " << f.id << " that is not in the truth";
    EXPECT_TRUE(seen.insert(f.id).second) << what << ": id " << f.id << " reported twice";
    EXPECT_LE(max_corner_error(f.corners, it->second->corners), tol) << what << ": id " << f.id;
  }
  EXPECT_EQ(seen.size(), truth.size()) << what << ": found " << seen.size() << " of " << truth.size();
}

std::vector<Found> detect(const std::string &element, const cv::Mat &img, const std::string &format = "BGR",
                          std::string *error = nullptr) {
  uwtest::RunResult r = uwtest::run_on_image(img, format, element);
  if (error) *error = r.error;
  else EXPECT_EQ(r.error, "") << element;
  if (r.buffers.empty()) return {};
  return uwtest::markers_of(r.buffers[0]);
}

// The detectors that reproduce OpenCV's ground truth on the tutorial photos.
const char *kArucoLike[] = {"arucodetect", "uwaruco"};

bool have_element(const std::string &name) {
  GstElementFactory *f = gst_element_factory_find(name.c_str());
  if (f) gst_object_unref(f);
  return f != nullptr;
}

}  // namespace

class ArucoLike : public ::testing::TestWithParam<const char *> {
 protected:
  void SetUp() override {
    if (!have_element(GetParam())) GTEST_SKIP() << GetParam() << " is not built yet";
  }
};

TEST_P(ArucoLike, SingleMarkersPhoto) {
  UW_REQUIRE_DATA();
  double tol = 0;
  auto truth = ground_truth("singlemarkersoriginal.jpg", &tol);
  auto found = detect(std::string(GetParam()) + " dictionary=DICT_6X6_250",
                      uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"));
  expect_matches(found, truth, tol, GetParam());
}

TEST_P(ArucoLike, CustomDictionaryPhoto) {
  UW_REQUIRE_DATA();
  double tol = 0;
  auto truth = ground_truth("gboriginal.jpg", &tol);
  auto found = detect(std::string(GetParam()) + " dictionary-file=" +
                          uwtest::data_path("markers/opencv/tutorial_dict.yml"),
                      uwtest::load_bgr("markers/opencv/gboriginal.jpg"));
  expect_matches(found, truth, tol, GetParam());
  for (const auto &f : found) EXPECT_EQ(f.family, "tutorial_dict.yml");
}

TEST_P(ArucoLike, CharucoPhoto) {
  UW_REQUIRE_DATA();
  double tol = 0;
  auto truth = ground_truth("choriginal.jpg", &tol);
  auto found = detect(std::string(GetParam()) + " dictionary=DICT_6X6_250",
                      uwtest::load_bgr("markers/opencv/choriginal.jpg"));
  expect_matches(found, truth, tol, GetParam());
}

TEST_P(ArucoLike, SmallDictionaryReportsOnlyItsIds) {
  UW_REQUIRE_DATA();
  auto found = detect(std::string(GetParam()) + " dictionary=DICT_6X6_50",
                      uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"));
  std::set<int> ids;
  for (const auto &f : found) ids.insert(f.id);
  EXPECT_EQ(ids, (std::set<int>{23, 40}));
  EXPECT_EQ(found.size(), 2u);
}

TEST_P(ArucoLike, SameMarkersInEveryFormat) {
  UW_REQUIRE_DATA();
  cv::Mat img = uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg");
  const std::string el = std::string(GetParam()) + " dictionary=DICT_6X6_250";
  auto ref = detect(el, img, "GRAY8");
  ASSERT_EQ(ref.size(), 6u);
  for (const char *fmt : {"I420", "NV12", "BGRx", "RGB", "YV12", "NV21", "Y42B", "Y444", "xRGB", "RGBA"}) {
    auto got = detect(el, img, fmt);
    ASSERT_EQ(got.size(), ref.size()) << fmt;
    std::map<int, Found> by_id;
    for (auto &f : got) by_id[f.id] = f;
    for (auto &r : ref) {
      ASSERT_TRUE(by_id.count(r.id)) << fmt << " lacks id " << r.id;
      // Packed RGB goes through our luma conversion, videoconvert's YUV through its own:
      // a grey level of difference can move a corner by a fraction of a pixel.
      EXPECT_LE(max_corner_error(by_id[r.id].corners, r.corners), 1.0) << fmt << " id " << r.id;
    }
  }
}

TEST_P(ArucoLike, OddWidthPaddedStride) {
  UW_REQUIRE_DATA();
  cv::Mat img = uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg");
  cv::Mat odd;  // 641 wide: GRAY8 rows padded to 644, I420 chroma rows of 321 padded to 324
  cv::copyMakeBorder(img, odd, 0, 0, 0, 641 - img.cols, cv::BORDER_REPLICATE);
  double tol = 0;
  auto truth = ground_truth("singlemarkersoriginal.jpg", &tol);
  for (const char *fmt : {"GRAY8", "I420", "BGR", "NV12"}) {
    auto found = detect(std::string(GetParam()) + " dictionary=DICT_6X6_250", odd, fmt);
    expect_matches(found, truth, tol, std::string(GetParam()) + " " + fmt);
  }
}

TEST_P(ArucoLike, NothingOnUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  int images = 0;
  for (const char *sub : {"underwater/suim", "underwater/euvp"}) {
    DIR *d = opendir(uwtest::data_path(sub).c_str());
    ASSERT_NE(d, nullptr);
    while (dirent *e = readdir(d)) {
      std::string n = e->d_name;
      if (n.size() < 4 || (n.substr(n.size() - 4) != ".jpg" && n.substr(n.size() - 4) != ".png")) continue;
      cv::Mat img = uwtest::load_bgr(std::string(sub) + "/" + n);
      auto found = detect(GetParam(), img);
      EXPECT_TRUE(found.empty()) << GetParam() << " found " << found.size() << " markers on " << n;
      ++images;
    }
    closedir(d);
  }
  EXPECT_GE(images, 30);
}

INSTANTIATE_TEST_SUITE_P(Detectors, ArucoLike, ::testing::ValuesIn(kArucoLike));

// ------------------------------------------------------------------ every detector

const char *kAllDetectors[] = {"arucodetect", "aruco3detect", "uwaruco", "apriltagdetect"};

class AnyDetector : public ::testing::TestWithParam<const char *> {
 protected:
  void SetUp() override {
    if (!have_element(GetParam())) GTEST_SKIP() << GetParam() << " is not built yet";
  }
};

// A synthetic board the tests draw themselves: DICT_6X6_50 ids 0..3, 120 px, wide quiet zone.
static cv::Mat synthetic_board() {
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
  return img;
}

TEST_P(AnyDetector, FindsSyntheticBoard) {
  auto found = detect(GetParam(), synthetic_board());
  std::set<int> ids;
  for (auto &f : found) ids.insert(f.id);
  EXPECT_EQ(ids, (std::set<int>{0, 1, 2, 3})) << GetParam();
  for (auto &f : found) EXPECT_EQ(f.family, "DICT_6X6_50");
}

TEST_P(AnyDetector, MessageCarriesWhatTheMetaCarries) {
  uwtest::RunResult r = uwtest::run_on_image(synthetic_board(), "I420",
                                             std::string(GetParam()) + " post-messages=true", 3);
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 3u);
  std::vector<GstStructure *> msgs;
  for (auto *s : r.messages)
    if (gst_structure_has_name(s, "uw-markers")) msgs.push_back(s);
  ASSERT_EQ(msgs.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    auto found = uwtest::markers_of(r.buffers[i]);
    GstStructure *s = msgs[i];
    guint64 frame = 99, ts = 0;
    gint w = 0, h = 0;
    EXPECT_TRUE(gst_structure_get_uint64(s, "frame", &frame));
    EXPECT_EQ(frame, i);
    EXPECT_TRUE(gst_structure_get_uint64(s, "timestamp", &ts));
    EXPECT_EQ(ts, GST_BUFFER_PTS(r.buffers[i]));
    gst_structure_get_int(s, "width", &w);
    gst_structure_get_int(s, "height", &h);
    EXPECT_EQ(w, 640);
    EXPECT_EQ(h, 480);
    EXPECT_STREQ(gst_structure_get_string(s, "detector"), GetParam());
    const GValue *list = gst_structure_get_value(s, "markers");
    ASSERT_EQ(gst_value_list_get_size(list), found.size());
    for (guint k = 0; k < found.size(); ++k) {
      const GstStructure *m = gst_value_get_structure(gst_value_list_get_value(list, k));
      gint id = -1;
      gst_structure_get_int(m, "id", &id);
      EXPECT_EQ(id, found[k].id);
      EXPECT_STREQ(gst_structure_get_string(m, "family"), found[k].family.c_str());
      const GValue *c = gst_structure_get_value(m, "corners");
      for (guint j = 0; j < 8; ++j)
        EXPECT_FLOAT_EQ((float) g_value_get_double(gst_value_array_get_value(c, j)), found[k].corners[j]);
    }
  }
}

// A frame the base class drops as late (QoS) keeps its number: the frames after it carry
// their index in the stream, not a count of the frames detected, so they still match
// their truth. A QoS event as a late sink sends it makes the first frames late.
TEST_P(AnyDetector, FramesDroppedAsLateKeepTheirIndex) {
  GError *err = nullptr;
  GstElement *p = gst_parse_launch((std::string("appsrc name=src format=time caps=video/x-raw,format=GRAY8,"
                                                "width=160,height=120,framerate=30/1 ! ") +
                                    GetParam() + " name=det ! fakesink name=sink sync=false").c_str(), &err);
  ASSERT_EQ(err, nullptr) << err->message;
  GstElement *src = gst_bin_get_by_name(GST_BIN(p), "src"), *det = gst_bin_get_by_name(GST_BIN(p), "det"),
             *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  std::vector<std::pair<guint64, GstClockTime>> seen;  // meta frame, pts
  GstPad *sinkpad = gst_element_get_static_pad(sink, "sink");
  gst_pad_add_probe(sinkpad, GST_PAD_PROBE_TYPE_BUFFER, [](GstPad *, GstPadProbeInfo *info, gpointer d) {
        GstBuffer *b = GST_PAD_PROBE_INFO_BUFFER(info);
        UwMarkerMeta *m = uw_buffer_get_marker_meta(b, nullptr);
        static_cast<std::vector<std::pair<guint64, GstClockTime>> *>(d)->push_back({m ? m->frame : ~0ull, GST_BUFFER_PTS(b)});
        return GST_PAD_PROBE_OK;
      }, &seen, nullptr);
  gst_object_unref(sinkpad);
  ASSERT_NE(gst_element_set_state(p, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE);
  // Running time 0 was 50 ms late: the base class skips everything up to 100 ms.
  GstPad *detsrc = gst_element_get_static_pad(det, "src");
  ASSERT_TRUE(gst_pad_send_event(detsrc, gst_event_new_qos(GST_QOS_TYPE_UNDERFLOW, 1.0, 50 * GST_MSECOND, 0)));
  gst_object_unref(detsrc);
  const GstClockTime period = GST_SECOND / 30;
  const int pushed = 10;
  for (int i = 0; i < pushed; ++i) {
    GstBuffer *b = gst_buffer_new_allocate(nullptr, 160 * 120, nullptr);
    gst_buffer_memset(b, 0, 100, 160 * 120);
    GST_BUFFER_PTS(b) = i * period;
    GST_BUFFER_DURATION(b) = period;
    ASSERT_EQ(gst_app_src_push_buffer(GST_APP_SRC(src), b), GST_FLOW_OK);
  }
  gst_app_src_end_of_stream(GST_APP_SRC(src));
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_timed_pop_filtered(bus, 10 * GST_SECOND, (GstMessageType) (GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  ASSERT_NE(msg, nullptr);
  EXPECT_EQ(GST_MESSAGE_TYPE(msg), GST_MESSAGE_EOS);
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(src);
  gst_object_unref(det);
  gst_object_unref(sink);
  gst_object_unref(p);
  ASSERT_FALSE(seen.empty());
  EXPECT_LT(seen.size(), (size_t) pushed) << "no frame was dropped as late";
  for (const auto &[frame, pts] : seen) EXPECT_EQ(frame, pts / period) << "frame at " << pts;
}

TEST_P(AnyDetector, MetaSurvivesTeeQueueConvertAndScale) {
  const std::string desc = std::string("appsrc name=src ! videoconvert ! video/x-raw,format=I420 ! ") +
                           GetParam() + " ! tee name=t ! queue ! videoconvert ! video/x-raw,format=BGRx ! "
                           "videoscale ! video/x-raw,width=320,height=240 ! appsink name=sink "
                           "t. ! queue ! fakesink";
  cv::Mat img = synthetic_board();
  uwtest::RunResult ref = uwtest::run_on_image(img, "I420", GetParam());
  uwtest::RunResult r = uwtest::run_launch(desc, {img}, "video/x-raw,format=BGR,width=640,height=480,framerate=30/1");
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 1u);
  auto before = uwtest::markers_of(ref.buffers[0]);
  auto after = uwtest::markers_of(r.buffers[0]);
  ASSERT_EQ(before.size(), 4u);
  ASSERT_EQ(after.size(), before.size());
  UwMarkerMeta *meta = uw_buffer_get_marker_meta(r.buffers[0], nullptr);
  EXPECT_EQ(meta->width, 320);
  EXPECT_EQ(meta->height, 240);
  for (size_t i = 0; i < after.size(); ++i) {
    EXPECT_EQ(after[i].id, before[i].id);
    for (int k = 0; k < 8; ++k)  // half size: (x + 0.5) / 2 - 0.5
      EXPECT_NEAR(after[i].corners[k], (before[i].corners[k] + 0.5f) * 0.5f - 0.5f, 1e-3);
  }
  EXPECT_NE(uw_buffer_get_timing_meta(r.buffers[0]), nullptr);
}

// A detector behind a tee maps read-only: the pixel memory it passes on is the one it got.
TEST_P(AnyDetector, BehindTeeLeavesMemoryInPlace) {
  GError *err = nullptr;
  std::string desc = std::string("appsrc name=src caps=video/x-raw,format=GRAY8,width=640,height=480,framerate=30/1 ! "
                                 "tee name=t ! queue ! appsink name=a sync=false t. ! queue ! ") +
                     GetParam() + " ! appsink name=b sync=false";
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  ASSERT_EQ(err, nullptr);
  GstElement *src = gst_bin_get_by_name(GST_BIN(p), "src");
  GstElement *a = gst_bin_get_by_name(GST_BIN(p), "a");
  GstElement *b = gst_bin_get_by_name(GST_BIN(p), "b");
  g_object_set(src, "format", GST_FORMAT_TIME, NULL);
  ASSERT_NE(gst_element_set_state(p, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE);
  cv::Mat gray;
  cv::cvtColor(synthetic_board(), gray, cv::COLOR_BGR2GRAY);
  GstBuffer *buf = gst_buffer_new_allocate(nullptr, 640 * 480, nullptr);
  gst_buffer_fill(buf, 0, gray.data, 640 * 480);
  GST_BUFFER_PTS(buf) = 0;
  GstMapInfo map;
  gst_buffer_map(buf, &map, GST_MAP_READ);
  const guint8 *orig = map.data;
  gst_buffer_unmap(buf, &map);
  GstFlowReturn flow = GST_FLOW_OK;
  g_signal_emit_by_name(src, "push-buffer", buf, &flow);
  EXPECT_EQ(flow, GST_FLOW_OK);
  gst_buffer_unref(buf);
  GstSample *sa = nullptr, *sb = nullptr;
  g_signal_emit_by_name(a, "pull-sample", &sa);
  g_signal_emit_by_name(b, "pull-sample", &sb);
  ASSERT_NE(sa, nullptr);
  ASSERT_NE(sb, nullptr);
  for (GstSample *s : {sa, sb}) {
    GstBuffer *out = gst_sample_get_buffer(s);
    gst_buffer_map(out, &map, GST_MAP_READ);
    EXPECT_EQ(map.data, orig) << "pixel memory was copied";
    gst_buffer_unmap(out, &map);
  }
  EXPECT_EQ(uwtest::markers_of(gst_sample_get_buffer(sb)).size(), 4u);
  gst_sample_unref(sa);
  gst_sample_unref(sb);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(src);
  gst_object_unref(a);
  gst_object_unref(b);
  gst_object_unref(p);
}

TEST_P(AnyDetector, TinyFramesPassWithNoMarker) {
  for (cv::Size sz : {cv::Size(1, 1), cv::Size(7, 5), cv::Size(1, 9), cv::Size(9, 1)}) {
    cv::Mat img(sz, CV_8UC3, cv::Scalar(128, 128, 128));
    for (const char *fmt : {"GRAY8", "BGR"}) {
      uwtest::RunResult r = uwtest::run_on_image(img, fmt, GetParam());
      EXPECT_EQ(r.error, "") << sz << " " << fmt;
      ASSERT_EQ(r.buffers.size(), 1u);
      EXPECT_TRUE(uwtest::markers_of(r.buffers[0]).empty());
    }
  }
}

TEST_P(AnyDetector, UnknownDictionaryFailsToStart) {
  std::string error;
  detect(std::string(GetParam()) + " dictionary=DICT_9X9_7", synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find("DICT_9X9_7"), std::string::npos) << error;
}

TEST_P(AnyDetector, MissingDictionaryFileFailsToStart) {
  std::string error;
  detect(std::string(GetParam()) + " dictionary-file=/nonexistent/dict.yml", synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find("/nonexistent/dict.yml"), std::string::npos) << error;
}

TEST_P(AnyDetector, MalformedDictionaryFileFailsToStart) {
  const std::string path = ::testing::TempDir() + "/uw_bad_dict.yml";
  std::ofstream(path) << "%YAML:1.0\nnmarkers: 2\nmarkersize: 6\nmarker_0: \"1010\"\n";
  std::string error;
  detect(std::string(GetParam()) + " dictionary-file=" + path, synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("marker_0"), std::string::npos) << error;
  std::ofstream(path) << "this: is: not [yaml\n";
  detect(std::string(GetParam()) + " dictionary-file=" + path, synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find(path), std::string::npos) << error;
}

INSTANTIATE_TEST_SUITE_P(Detectors, AnyDetector, ::testing::ValuesIn(kAllDetectors));

// ------------------------------------------------------------------ arucodetect

TEST(ArucoDetect, ParamsFileFromOpenCV) {
  UW_REQUIRE_DATA();
  auto found = detect("arucodetect dictionary=DICT_6X6_250 params-file=" +
                          uwtest::data_path("markers/opencv/detector_params.yml"),
                      uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"));
  EXPECT_EQ(found.size(), 6u);
}

TEST(ArucoDetect, MissingOrMalformedParamsFile) {
  std::string error;
  detect("arucodetect params-file=/nonexistent/params.yml", synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find("/nonexistent/params.yml"), std::string::npos) << error;
  const std::string path = ::testing::TempDir() + "/uw_bad_params.yml";
  std::ofstream(path) << "%YAML:1.0\nadaptiveThreshWinSizeMin: [ 3, \n";
  detect("arucodetect params-file=" + path, synthetic_board(), "BGR", &error);
  EXPECT_NE(error.find(path), std::string::npos) << error;
}

TEST(ArucoDetect, ParamsFileKeysAndRangesAreChecked) {
  // A key that is no parameter: the element starts and warns, naming it; a value outside
  // the property's range: it does not start, and the error names the key, value and line.
  const std::string path = ::testing::TempDir() + "/uw_params_keys.yml";
  std::ofstream(path) << "%YAML:1.0\nadaptiveThreshWinSizeMin: 5\ncameraMotionSpeed: 0.1\n";
  auto warned = uwtest::run_on_image(synthetic_board(), "BGR", "arucodetect params-file=" + path);
  EXPECT_EQ(warned.error, "");
  ASSERT_EQ(warned.warnings.size(), 1u);
  EXPECT_NE(warned.warnings[0].find("cameraMotionSpeed"), std::string::npos) << warned.warnings[0];
  std::ofstream(path) << "%YAML:1.0\nminOtsuStdDev: 300\n";
  auto refused = uwtest::run_on_image(synthetic_board(), "BGR", "arucodetect params-file=" + path);
  EXPECT_NE(refused.error.find("line 2: minOtsuStdDev: 300 is not in 0..255"), std::string::npos) << refused.error;
  EXPECT_TRUE(refused.buffers.empty());
}

TEST(Aruco3Detect, FindsTheLargerMarkers) {
  UW_REQUIRE_DATA();
  // The photo's six markers are 35-48 px wide in a 640 px image. OpenCV 4.6's ARUco3 finds
  // only the three of 40 px and more here even without downscaling (ratio 0).
  double tol = 0;
  auto truth = ground_truth("singlemarkersoriginal.jpg", &tol);
  auto found = detect("aruco3detect dictionary=DICT_6X6_250 min-marker-length-ratio=0",
                      uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"));
  std::map<int, const Truth *> by_id;
  for (auto &t : truth) by_id[t.id] = &t;
  int large = 0;
  for (auto &t : truth)
    if (std::hypot(t.corners[2] - t.corners[0], t.corners[3] - t.corners[1]) >= 40) ++large;
  EXPECT_GE((int) found.size(), large);
  for (auto &f : found) {
    ASSERT_TRUE(by_id.count(f.id)) << "false marker " << f.id;
    EXPECT_LE(max_corner_error(f.corners, by_id[f.id]->corners), tol);
  }
}

// Issue 20: aruco3detect refuses, at caps, the settings OpenCV 4.6's ARUco3 fails on (its
// pyramid lacks the level it reads): the prediction must never let through a frame size
// detectMarkers throws on, and refuses only what OpenCV throws on.
TEST(Aruco3FrameCheck, RefusesExactlyTheSizesOpenCvThrowsOn) {
  int refused = 0, checked = 0;
  for (const cv::Size size : {cv::Size(24, 24), cv::Size(64, 48), cv::Size(320, 240), cv::Size(640, 480),
                              cv::Size(1920, 1080), cv::Size(1080, 1920), cv::Size(4000, 30)}) {
    const cv::Mat gray(size, CV_8UC1, cv::Scalar(128));
    for (int canonical : {8, 16, 32, 64, 128, 256, 512, 1024}) {
      for (float ratio : {0.f, 0.02f, 0.05f, 0.2f, 1.f}) {
        const cv::aruco::DetectorParameters p = uwar::detect::aruco3_parameters(ratio, canonical);
        const std::string problem = uwar::detect::aruco3_frame_problem(p, size.width, size.height);
        uwar::detect::cvaruco::Detector opencv(uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), p);
        std::vector<std::vector<cv::Point2f>> corners, rejected;
        std::vector<int> ids;
        bool threw = false;
        try {
          opencv.detect(gray, corners, ids, rejected);
        } catch (const cv::Exception &) {
          threw = true;
        }
        EXPECT_EQ(threw, !problem.empty()) << size << " canonical " << canonical << " ratio " << ratio << ": "
                                           << problem;
        refused += !problem.empty();
        ++checked;
      }
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_LT(refused, checked);
  std::cout << "ARUco3 frame check: " << refused << " of " << checked << " settings x sizes refused\n";
}
