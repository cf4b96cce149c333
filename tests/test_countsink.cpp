// Scoring: the truth-matching rules (uwar::score, lib/core) and uwcountsink in real
// pipelines (appsrc ! arucodetect ! uwcountsink) on frames the test renders, with a
// truth meta attached by a pad probe (what uwscenesrc does for synthetic video).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <gst/app/gstappsrc.h>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/score/match.hpp"
#include "uwar/uwarmeta.h"

using uwar::score::FrameMatch;
using uwar::score::Quad;

namespace {

// ---- a tiny JSON reader, enough to check the sink's lines (OpenCV's rejects null/true)
struct Json {
  enum Kind { Null, Bool, Number, String, Array, Object } kind = Null;
  double num = 0;
  bool b = false;
  std::string str;
  std::vector<Json> items;
  std::map<std::string, Json> fields;
  const Json &operator[](const std::string &k) const {
    auto it = fields.find(k);
    if (it == fields.end()) throw std::runtime_error("no field " + k);
    return it->second;
  }
  const Json &operator[](size_t i) const { return items.at(i); }
  bool has(const std::string &k) const { return fields.count(k) > 0; }
};

struct JsonParser {
  const std::string &s;
  size_t p = 0;
  void ws() { while (p < s.size() && isspace((unsigned char) s[p])) ++p; }
  bool eat(const char *lit) {
    size_t n = strlen(lit);
    if (s.compare(p, n, lit) == 0) return p += n, true;
    return false;
  }
  std::string string() {
    std::string out;
    if (s[p++] != '"') throw std::runtime_error("expected string at " + std::to_string(p));
    while (s.at(p) != '"') {
      if (s[p] == '\\') {
        ++p;
        if (s[p] == 'u') out += (char) std::stoi(s.substr(p + 1, 4), nullptr, 16), p += 4;
        else out += s[p] == 'n' ? '\n' : s[p];
        ++p;
      } else out += s[p++];
    }
    ++p;
    return out;
  }
  Json value() {
    ws();
    Json j;
    if (eat("null")) return j;
    if (eat("true")) return j.kind = Json::Bool, j.b = true, j;
    if (eat("false")) return j.kind = Json::Bool, j;
    if (s.at(p) == '"') return j.kind = Json::String, j.str = string(), j;
    if (s[p] == '[') {
      j.kind = Json::Array;
      ++p, ws();
      if (s[p] == ']') return ++p, j;
      for (;;) {
        j.items.push_back(value());
        ws();
        if (s.at(p++) == ']') return j;
      }
    }
    if (s[p] == '{') {
      j.kind = Json::Object;
      ++p, ws();
      if (s[p] == '}') return ++p, j;
      for (;;) {
        ws();
        std::string k = string();
        ws();
        if (s.at(p++) != ':') throw std::runtime_error("expected ':'");
        j.fields[k] = value();
        ws();
        if (s.at(p++) == '}') return j;
      }
    }
    size_t used = 0;
    j.kind = Json::Number;
    j.num = std::stod(s.substr(p), &used);
    p += used;
    return j;
  }
};

Json parse_json(const std::string &text) {
  JsonParser jp{text};
  Json j = jp.value();
  jp.ws();
  if (jp.p != text.size()) throw std::runtime_error("trailing characters in " + text);
  return j;
}

std::vector<std::string> read_lines(const std::string &path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

std::string slurp(const std::string &path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Quad quad(const char *family, int id, float x, float y, float side) {
  Quad q;
  q.family = family;
  q.id = id;
  const float c[8] = {x, y, x + side, y, x + side, y + side, x, y + side};
  std::copy(c, c + 8, q.corners);
  return q;
}

Quad shifted(Quad q, float dx, float dy) {
  for (int k = 0; k < 4; ++k) q.corners[2 * k] += dx, q.corners[2 * k + 1] += dy;
  return q;
}

// A temporary folder for a test's files, removed at the end.
struct TempDir {
  std::string path;
  TempDir() {
    char tmpl[] = "/tmp/uwcountsink-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() {
    std::string cmd = "rm -rf '" + path + "'";
    if (system(cmd.c_str()) != 0) fprintf(stderr, "could not remove %s\n", path.c_str());
  }
  std::string operator/(const std::string &name) const { return path + "/" + name; }
};

}  // namespace

// ---------------------------------------------------------------- matching rules

TEST(Match, ExactMatchIsTruePositiveWithZeroError) {
  std::vector<Quad> truth = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  std::vector<Quad> det = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 1u);
  EXPECT_EQ(m.fp, 0u);
  EXPECT_EQ(m.misses, 0u);
  EXPECT_EQ(m.truth_to_detection[0], 0);
  EXPECT_DOUBLE_EQ(m.truth_error[0], 0.0);
}

TEST(Match, WrongIdIsOneFalsePositiveAndOneMiss) {
  std::vector<Quad> truth = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  std::vector<Quad> det = {quad("DICT_6X6_50", 4, 10, 10, 50)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 0u);
  EXPECT_EQ(m.fp, 1u);
  EXPECT_EQ(m.misses, 1u);
}

TEST(Match, WrongFamilyDoesNotMatch) {
  std::vector<Quad> truth = {quad("tag36h11", 3, 10, 10, 50)};
  std::vector<Quad> det = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 0u);
  EXPECT_EQ(m.fp, 1u);
  EXPECT_EQ(m.misses, 1u);
}

// The same marker as OpenCV 4.6 reads it: id as libapriltag's, corners half a turn on.
Quad half_turned(Quad q, const char *family) {
  Quad r = q;
  r.family = family;
  for (int k = 0; k < 4; ++k)
    r.corners[2 * k] = q.corners[2 * ((k + 2) % 4)], r.corners[2 * k + 1] = q.corners[2 * ((k + 2) % 4) + 1];
  return r;
}

TEST(Match, OpenCvsAprilTagDictionaryAndLibapriltagsFamilyAreOneFamilyReadHalfATurnApart) {
  for (const auto &[cv_name, native] : {std::pair<const char *, const char *>{"DICT_APRILTAG_36h11", "tag36h11"},
                                        {"DICT_APRILTAG_25h9", "tag25h9"}, {"DICT_APRILTAG_16h5", "tag16h5"}}) {
    EXPECT_EQ(uwar::score::canonical_family(cv_name), native);
    EXPECT_EQ(uwar::score::corner_shift(cv_name, native), 2);
    EXPECT_EQ(uwar::score::corner_shift(native, cv_name), 2);
    const Quad printed = shifted(quad(native, 3, 10, 10, 50), 0.3f, 0.4f);  // 0.5 px off
    for (const auto &[truth_name, det_name] : {std::pair{native, cv_name}, std::pair{cv_name, native}}) {
      std::vector<Quad> truth = {quad(truth_name, 3, 10, 10, 50)};
      std::vector<Quad> det = {half_turned(printed, det_name)};
      FrameMatch m;
      uwar::score::match_frame(truth, det, 5, m);
      EXPECT_EQ(m.tp, 1u) << truth_name << " vs " << det_name;
      EXPECT_EQ(m.fp, 0u);
      EXPECT_NEAR(m.truth_error[0], 0.5, 1e-5);
      EXPECT_NEAR(m.squared_corner_error, 4 * 0.25, 1e-4);
      // Corners in the same order are a quarter or half a turn off: no match.
      std::vector<Quad> unturned = {printed};
      unturned[0].family = det_name;
      uwar::score::match_frame(truth, unturned, 5, m);
      EXPECT_EQ(m.tp, 0u) << truth_name << " vs " << det_name;
    }
  }
  EXPECT_EQ(uwar::score::canonical_family("DICT_APRILTAG_36h10"), "DICT_APRILTAG_36h10");
  EXPECT_EQ(uwar::score::corner_shift("DICT_APRILTAG_36h11", "tag25h9"), -1);
  EXPECT_EQ(uwar::score::corner_shift("DICT_6X6_50", "DICT_6X6_50"), 0);
}

TEST(Match, CornersBeyondMatchDistanceAreFalsePositiveAndMiss) {
  std::vector<Quad> truth = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  FrameMatch m;
  // Every corner 3-4-5 away: mean distance 5 matches at 5 px, not at 4.9.
  std::vector<Quad> det = {shifted(truth[0], 3, 4)};
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 1u);
  EXPECT_NEAR(m.truth_error[0], 5.0, 1e-6);
  uwar::score::match_frame(truth, det, 4.9, m);
  EXPECT_EQ(m.tp, 0u);
  EXPECT_EQ(m.fp, 1u);
  EXPECT_EQ(m.misses, 1u);
}

TEST(Match, MarkerFoundTwiceCountsOnceTheOtherIsFalsePositive) {
  std::vector<Quad> truth = {quad("DICT_6X6_50", 3, 10, 10, 50)};
  // The second detection is the closer one: it must be the match.
  std::vector<Quad> det = {shifted(truth[0], 2, 0), shifted(truth[0], 1, 0)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 1u);
  EXPECT_EQ(m.fp, 1u);
  EXPECT_EQ(m.misses, 0u);
  EXPECT_EQ(m.truth_to_detection[0], 1);
  EXPECT_EQ(m.detection_to_truth[0], -1);
}

TEST(Match, TwoMarkersWithTheSameIdPairByDistance) {
  // Truth holds id 3 twice (two copies printed); each detection goes to its own copy.
  std::vector<Quad> truth = {quad("DICT_6X6_50", 3, 10, 10, 50), quad("DICT_6X6_50", 3, 200, 10, 50)};
  std::vector<Quad> det = {shifted(truth[1], 1, 0), shifted(truth[0], 0, 1)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_EQ(m.tp, 2u);
  EXPECT_EQ(m.truth_to_detection[0], 1);
  EXPECT_EQ(m.truth_to_detection[1], 0);
}

TEST(Match, CornerErrorsAndTotalsWorkedByHand) {
  std::vector<Quad> truth = {quad("DICT_6X6_50", 1, 0, 0, 40), quad("DICT_6X6_50", 2, 100, 0, 40)};
  // id 1 off by (3,4) at every corner (squared error 25 per corner), id 2 missed, id 9 FP.
  std::vector<Quad> det = {shifted(truth[0], 3, 4), quad("DICT_6X6_50", 9, 300, 0, 40)};
  FrameMatch m;
  uwar::score::match_frame(truth, det, 5, m);
  EXPECT_DOUBLE_EQ(m.squared_corner_error, 100.0);
  EXPECT_EQ(m.n_corners, 4u);
  uwar::score::ScoreTotals totals;
  totals.add(m);
  // Second frame: both found exactly.
  std::vector<Quad> det2 = truth;
  uwar::score::match_frame(truth, det2, 5, m);
  totals.add(m);
  EXPECT_EQ(totals.frames, 2u);
  EXPECT_EQ(totals.tp, 3u);
  EXPECT_EQ(totals.fp, 1u);
  EXPECT_EQ(totals.misses, 1u);
  EXPECT_DOUBLE_EQ(totals.recall(), 3.0 / 4);
  EXPECT_DOUBLE_EQ(totals.precision(), 3.0 / 4);
  EXPECT_DOUBLE_EQ(totals.corner_rmse(), std::sqrt(100.0 / 12));
}

TEST(Match, EmptyFramesAndBadDistance) {
  FrameMatch m;
  uwar::score::match_frame({}, {}, 5, m);
  EXPECT_EQ(m.tp + m.fp + m.misses, 0u);
  uwar::score::ScoreTotals t;
  t.add(m);
  EXPECT_EQ(t.recall(), 0.0);
  EXPECT_EQ(t.precision(), 0.0);
  EXPECT_THROW(uwar::score::match_frame({}, {}, -1, m), std::invalid_argument);
}

TEST(Match, QuadSizeIsSideOfEqualAreaSquare) {
  EXPECT_NEAR(uwar::score::quad_size_px(quad("x", 0, 5, 7, 32)), 32.0, 1e-9);
  Quad rect = quad("x", 0, 0, 0, 10);
  rect.corners[2] = rect.corners[4] = 40;  // 40 x 10: area 400, side 20
  EXPECT_NEAR(uwar::score::quad_size_px(rect), 20.0, 1e-9);
}

// ---------------------------------------------------------------- the element

namespace {

const int kW = 320, kH = 240, kSide = 80;

// Frame i: DICT_6X6_50 id 7 with its top-left at (20 + 10 i, 40), on white.
cv::Mat render_frame(int i, cv::Point *tl = nullptr) {
  cv::Mat img(kH, kW, CV_8UC3, cv::Scalar::all(255));
  cv::Mat marker;
  uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), 7, kSide, marker, 1);
  cv::Point p(20 + 10 * i, 40);
  cv::cvtColor(marker, img(cv::Rect(p.x, p.y, kSide, kSide)), cv::COLOR_GRAY2BGR);
  if (tl) *tl = p;
  return img;
}

struct Probe {
  bool add_truth = false;
  guint64 frame = 0;
};

// Adds the truth uwscenesrc would: id 7 where it is drawn, offset by (0.3, 0.4) px from
// the corners the detector reports for it (so every corner error is exactly 0.5 px), and
// id 9 that is not in the image.
GstPadProbeReturn add_truth(GstPad *, GstPadProbeInfo *info, gpointer data) {
  auto *probe = static_cast<Probe *>(data);
  GstBuffer *buf = gst_buffer_make_writable(GST_PAD_PROBE_INFO_BUFFER(info));
  GST_PAD_PROBE_INFO_DATA(info) = buf;
  UwMarkerMeta *meta = uw_buffer_add_marker_meta(buf, "uwscenesrc", kW, kH);
  meta->flags = UW_MARKER_META_FLAG_TRUTH;
  meta->frame = probe->frame;
  const float x = 20 + 10 * probe->frame + 0.3f, y = 40 + 0.4f;
  UwMarker m;
  uw_marker_init(&m);
  m.id = 7;
  m.family = g_quark_from_static_string("DICT_6X6_50");
  const float c[8] = {x, y, x + kSide - 1, y, x + kSide - 1, y + kSide - 1, x, y + kSide - 1};
  std::copy(c, c + 8, m.corners);
  uw_marker_meta_add_marker(meta, &m);
  m.id = 9;
  uw_marker_meta_add_marker(meta, &m);
  probe->frame++;
  return GST_PAD_PROBE_OK;
}

struct CounterRun {
  std::vector<std::string> order;  // bus messages: "uw-summary", "eos", "error"
  std::string error;
  std::vector<GstBuffer *> buffers;
  GstStructure *summary = nullptr;
  ~CounterRun() {
    for (auto *b : buffers) gst_buffer_unref(b);
    if (summary) gst_structure_free(summary);
  }
};

GstFlowReturn keep_sample(GstElement *sink, gpointer data) {
  GstSample *s = nullptr;
  g_signal_emit_by_name(sink, "pull-sample", &s);
  if (!s) return GST_FLOW_ERROR;
  static_cast<CounterRun *>(data)->buffers.push_back(gst_buffer_ref(gst_sample_get_buffer(s)));
  gst_sample_unref(s);
  return GST_FLOW_OK;
}

// appsrc ! videoconvert ! arucodetect name=det ! tee ! (uwcountsink SINKPROPS, appsink):
// the appsink receives the very buffers the counter logged. eos=false stops the
// pipeline after the frames without EOS (an early stop).
void run_counter(const std::string &sink_props, int frames, bool truth, CounterRun &run, bool eos = true) {
  const std::string desc =
      "appsrc name=src format=time ! videoconvert ! arucodetect name=det ! tee name=t "
      "t. ! queue ! uwcountsink name=count " + sink_props +
      " t. ! queue ! appsink name=sink sync=false emit-signals=true";
  GError *err = nullptr;
  GstElement *pipeline = gst_parse_launch(desc.c_str(), &err);
  ASSERT_TRUE(pipeline && !err) << (err ? err->message : "parse failed");
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipeline), "src");
  GstElement *det = gst_bin_get_by_name(GST_BIN(pipeline), "det");
  GstElement *sink = gst_bin_get_by_name(GST_BIN(pipeline), "sink");
  GstCaps *caps = gst_caps_from_string(("video/x-raw,format=BGR,width=" + std::to_string(kW) +
                                        ",height=" + std::to_string(kH) + ",framerate=30/1").c_str());
  g_object_set(src, "caps", caps, NULL);
  gst_caps_unref(caps);
  g_signal_connect(sink, "new-sample", G_CALLBACK(keep_sample), &run);
  Probe probe;
  if (truth) {
    GstPad *pad = gst_element_get_static_pad(det, "sink");
    gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER, add_truth, &probe, nullptr);
    gst_object_unref(pad);
  }
  GstBus *bus = gst_element_get_bus(pipeline);
  if (gst_element_set_state(pipeline, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE) {
    for (int i = 0; i < frames; ++i) {
      cv::Mat f = render_frame(i);
      GstBuffer *buf = gst_buffer_new_memdup(f.data, f.total() * f.elemSize());
      GST_BUFFER_PTS(buf) = i * GST_SECOND / 30;
      GST_BUFFER_DURATION(buf) = GST_SECOND / 30;
      gst_app_src_push_buffer(GST_APP_SRC(src), buf);
    }
    if (eos) gst_app_src_end_of_stream(GST_APP_SRC(src));
  }
  for (gint64 deadline = g_get_monotonic_time() + 30 * G_USEC_PER_SEC;;) {
    if (!eos && (int) run.buffers.size() >= frames) {
      g_usleep(200000);  // let the other branch log them too
      break;
    }
    GstMessage *msg = gst_bus_timed_pop(bus, 50 * GST_MSECOND);
    if (g_get_monotonic_time() > deadline) {
      run.error = "timeout";
      break;
    }
    if (!msg) continue;
    bool done = false;
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS) {
      run.order.push_back("eos");
      done = true;
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
      GError *e = nullptr;
      gst_message_parse_error(msg, &e, nullptr);
      run.error = e->message;
      g_error_free(e);
      run.order.push_back("error");
      done = true;
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ELEMENT &&
               gst_message_has_name(msg, "uw-summary")) {
      run.order.push_back("uw-summary");
      run.summary = gst_structure_copy(gst_message_get_structure(msg));
    }
    gst_message_unref(msg);
    if (done) break;
  }
  gst_element_set_state(pipeline, GST_STATE_NULL);
  gst_object_unref(bus);
  gst_object_unref(src);
  gst_object_unref(det);
  gst_object_unref(sink);
  gst_object_unref(pipeline);
}

}  // namespace

TEST(CountSink, LinesMatchTheMetadataAndSummaryComesBeforeEos) {
  TempDir dir;
  CounterRun run;
  const int n = 6;
  run_counter("location=" + dir / "frames.jsonl" + " summary-location=" + dir / "summary.json", n, false, run);
  ASSERT_EQ(run.error, "");
  ASSERT_EQ(run.order, (std::vector<std::string>{"uw-summary", "eos"}));
  ASSERT_EQ((int) run.buffers.size(), n);

  std::vector<std::string> lines = read_lines(dir / "frames.jsonl");
  ASSERT_EQ((int) lines.size(), n);
  guint64 found = 0;
  for (int i = 0; i < n; ++i) {
    Json j = parse_json(lines[i]);
    EXPECT_EQ(j["frame"].num, i);
    EXPECT_EQ((guint64) j["pts"].num, GST_BUFFER_PTS(run.buffers[i]));
    EXPECT_EQ(j["detector"].str, "arucodetect");
    std::vector<uwtest::Found> meta = uwtest::markers_of(run.buffers[i]);
    ASSERT_EQ(j["markers"].items.size(), meta.size()) << "frame " << i;
    ASSERT_EQ(meta.size(), 1u) << "the rendered marker is found in frame " << i;
    for (size_t k = 0; k < meta.size(); ++k) {
      const Json &m = j["markers"][k];
      EXPECT_EQ(m["id"].num, meta[k].id);
      EXPECT_EQ(m["family"].str, meta[k].family);
      EXPECT_FALSE(m["has_pose"].b);
      for (int c = 0; c < 8; ++c) EXPECT_NEAR(m["corners"][c].num, meta[k].corners[c], 1e-4);
    }
    found += meta.size();
    // The per-element times are those of the buffer's timing meta.
    UwTimingMeta *tm = uw_buffer_get_timing_meta(run.buffers[i]);
    ASSERT_NE(tm, nullptr);
    ASSERT_EQ(j["times_us"].fields.size(), tm->entries->len);
    for (guint e = 0; e < tm->entries->len; ++e) {
      const UwTiming &t = g_array_index(tm->entries, UwTiming, e);
      EXPECT_EQ((guint64) j["times_us"][g_quark_to_string(t.element)].num, t.time_us);
    }
    EXPECT_FALSE(j.has("truth"));
  }

  Json s = parse_json(slurp(dir / "summary.json"));
  EXPECT_TRUE(s["complete"].b);
  EXPECT_EQ(s["frames"].num, n);
  EXPECT_EQ(s["markers_found"].num, (double) found);
  ASSERT_EQ(s["per_id"].items.size(), 1u);
  EXPECT_EQ(s["per_id"][0]["id"].num, 7);
  EXPECT_EQ(s["per_id"][0]["count"].num, n);
  EXPECT_FALSE(s["has_truth"].b);
  EXPECT_FALSE(s.has("recall"));
  EXPECT_EQ(s["mean_ms"].fields.size(), 1u);

  ASSERT_NE(run.summary, nullptr);
  guint64 v = 0;
  gboolean complete = FALSE;
  EXPECT_TRUE(gst_structure_get_uint64(run.summary, "frames", &v));
  EXPECT_EQ(v, (guint64) n);
  EXPECT_TRUE(gst_structure_get_uint64(run.summary, "markers-found", &v));
  EXPECT_EQ(v, found);
  EXPECT_TRUE(gst_structure_get_boolean(run.summary, "complete", &complete) && complete);
  // The message carries the same JSON as the file.
  EXPECT_EQ(gst_structure_get_string(run.summary, "json"), slurp(dir / "summary.json"));
}

TEST(CountSink, ScoresAgainstTruthMeta) {
  TempDir dir;
  CounterRun run;
  const int n = 5;
  run_counter("location=" + dir / "frames.jsonl" + " summary-location=" + dir / "summary.json", n, true, run);
  ASSERT_EQ(run.error, "");
  std::vector<std::string> lines = read_lines(dir / "frames.jsonl");
  ASSERT_EQ((int) lines.size(), n);
  for (int i = 0; i < n; ++i) {
    Json j = parse_json(lines[i]);
    const Json &t = j["truth"];
    // id 7 is found where drawn; id 9 is in the truth but not in the image.
    EXPECT_EQ(t["tp"].num, 1) << lines[i];
    EXPECT_EQ(t["fp"].num, 0);
    EXPECT_EQ(t["misses"].num, 1);
    ASSERT_EQ(t["markers"].items.size(), 2u);
    EXPECT_TRUE(t["markers"][0]["found"].b);
    EXPECT_NEAR(t["markers"][0]["corner_error"].num, 0.5, 1e-5);
    EXPECT_NEAR(t["markers"][0]["size_px"].num, kSide - 1, 1e-3);
    EXPECT_FALSE(t["markers"][1]["found"].b);
    EXPECT_EQ(t["markers"][1]["corner_error"].kind, Json::Null);
    EXPECT_TRUE(j["markers"][0]["match"].b);
  }
  Json s = parse_json(slurp(dir / "summary.json"));
  EXPECT_TRUE(s["has_truth"].b);
  EXPECT_EQ(s["tp"].num, n);
  EXPECT_EQ(s["fp"].num, 0);
  EXPECT_EQ(s["misses"].num, n);
  EXPECT_DOUBLE_EQ(s["recall"].num, 0.5);
  EXPECT_DOUBLE_EQ(s["precision"].num, 1.0);
  EXPECT_NEAR(s["corner_rmse"].num, 0.5, 1e-5);
  double recall = 0;
  ASSERT_NE(run.summary, nullptr);
  EXPECT_TRUE(gst_structure_get_double(run.summary, "recall", &recall));
  EXPECT_DOUBLE_EQ(recall, 0.5);
}

TEST(CountSink, TightMatchDistanceTurnsMatchesIntoFalsePositivesAndMisses) {
  TempDir dir;
  CounterRun run;
  // The detector's corners sit 0.5 px from the truth's: 0.4 px is too tight.
  run_counter("match-distance=0.4 summary-location=" + dir / "summary.json", 3, true, run);
  ASSERT_EQ(run.error, "");
  Json s = parse_json(slurp(dir / "summary.json"));
  EXPECT_EQ(s["tp"].num, 0);
  EXPECT_EQ(s["fp"].num, 3);
  EXPECT_EQ(s["misses"].num, 6);
}

TEST(CountSink, DetectorFilterIgnoresOtherDetectors) {
  TempDir dir;
  CounterRun run;
  run_counter("detector=apriltagdetect location=" + dir / "frames.jsonl", 2, false, run);
  ASSERT_EQ(run.error, "");
  std::vector<std::string> lines = read_lines(dir / "frames.jsonl");
  ASSERT_EQ(lines.size(), 2u);
  for (const auto &l : lines) {
    Json j = parse_json(l);
    EXPECT_EQ(j["detector"].kind, Json::Null);  // no meta of that detector
    EXPECT_TRUE(j["markers"].items.empty());
  }
}

// A detector name that no detector of the stream has (a typo) scored nothing without a word
// (found by a new user): now a warning at the end names it and the detectors that were there.
TEST(CountSink, ADetectorNameNoDetectorOfTheStreamHasIsAWarningNamingThoseThatWere) {
  auto bogus = uwtest::run_launch("videotestsrc num-buffers=3 ! video/x-raw,width=160,height=120 ! arucodetect ! "
                                  "uwaruco ! uwcountsink detector=arucodetct");
  ASSERT_EQ(bogus.error, "");
  ASSERT_EQ(bogus.warnings.size(), 1u);
  EXPECT_NE(bogus.warnings[0].find("detector 'arucodetct': none of the 3 frames carried its markers"),
            std::string::npos) << bogus.warnings[0];
  EXPECT_NE(bogus.warnings[0].find("uwaruco"), std::string::npos) << bogus.warnings[0];
  auto right = uwtest::run_launch("videotestsrc num-buffers=3 ! video/x-raw,width=160,height=120 ! arucodetect ! "
                                  "uwaruco ! uwcountsink detector=arucodetect");
  EXPECT_EQ(right.error, "");
  EXPECT_TRUE(right.warnings.empty()) << right.warnings[0];
}

TEST(CountSink, StoppedWithoutEosWritesIncompleteSummary) {
  TempDir dir;
  CounterRun run;
  run_counter("location=" + dir / "frames.jsonl" + " summary-location=" + dir / "summary.json", 4, false, run,
              /*eos=*/false);
  ASSERT_EQ(run.error, "");
  EXPECT_TRUE(run.order.empty());
  Json s = parse_json(slurp(dir / "summary.json"));
  EXPECT_FALSE(s["complete"].b);
  EXPECT_EQ(s["frames"].num, 4);
  EXPECT_EQ(s["markers_found"].num, 4);
  EXPECT_EQ(read_lines(dir / "frames.jsonl").size(), 4u);
}

TEST(CountSink, UnwritableLocationFailsAtStartNamingThePath) {
  uwtest::RunResult r = uwtest::run_launch(
      "videotestsrc num-buffers=2 ! uwcountsink location=/nonexistent-uwar-dir/frames.jsonl");
  EXPECT_NE(r.error.find("/nonexistent-uwar-dir/frames.jsonl"), std::string::npos) << r.error;
  uwtest::RunResult r2 = uwtest::run_launch(
      "videotestsrc num-buffers=2 ! uwcountsink summary-location=/nonexistent-uwar-dir/summary.json");
  EXPECT_NE(r2.error.find("/nonexistent-uwar-dir/summary.json"), std::string::npos) << r2.error;
  EXPECT_EQ(access("/nonexistent-uwar-dir", F_OK), -1);
}

TEST(CountSink, FramesWithoutMetaAreLoggedToo) {
  TempDir dir;
  uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=3 ! uwcountsink location=" +
                                           dir / "f.jsonl" + " summary-location=" + dir / "s.json");
  ASSERT_EQ(r.error, "");
  std::vector<std::string> lines = read_lines(dir / "f.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_TRUE(parse_json(lines[2])["markers"].items.empty());
  Json s = parse_json(slurp(dir / "s.json"));
  EXPECT_EQ(s["frames"].num, 3);
  EXPECT_EQ(s["markers_found"].num, 0);
  EXPECT_TRUE(s["complete"].b);
}

// ---------------------------------------------------------------- files and completeness

namespace {

// Runs DESC (a gst-launch line with a uwcountsink) until EOS, or after an error until the
// uw-summary message (posted at EOS) arrives or 10 s pass: the sink sees the EOS that a
// source sends after an upstream error, and must not call that run complete.
struct SinkRun {
  std::string error;
  bool summary_posted = false, summary_complete = false;
};
SinkRun run_until_summary(const std::string &desc) {
  SinkRun r;
  GError *err = nullptr;
  GstElement *pipeline = gst_parse_launch(desc.c_str(), &err);
  if (!pipeline || err) {
    r.error = err ? err->message : "parse failed";
    if (err) g_error_free(err);
    return r;
  }
  GstBus *bus = gst_element_get_bus(pipeline);
  gst_element_set_state(pipeline, GST_STATE_PLAYING);
  for (gint64 deadline = g_get_monotonic_time() + 20 * G_USEC_PER_SEC; g_get_monotonic_time() < deadline;) {
    GstMessage *msg = gst_bus_timed_pop(bus, 50 * GST_MSECOND);
    if (!msg) continue;
    bool done = false;
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS) {
      done = true;
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR && r.error.empty()) {
      GError *e = nullptr;
      gst_message_parse_error(msg, &e, nullptr);
      r.error = e->message;
      g_error_free(e);
      deadline = std::min(deadline, g_get_monotonic_time() + 10 * G_USEC_PER_SEC);
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ELEMENT && gst_message_has_name(msg, "uw-summary")) {
      r.summary_posted = true;
      gboolean c = FALSE;
      gst_structure_get_boolean(gst_message_get_structure(msg), "complete", &c);
      r.summary_complete = c;
      done = true;
    }
    gst_message_unref(msg);
    if (done) break;
  }
  gst_element_set_state(pipeline, GST_STATE_NULL);
  gst_object_unref(bus);
  gst_object_unref(pipeline);
  return r;
}

bool is_char_device(const std::string &p) {
  struct stat st;
  return lstat(p.c_str(), &st) == 0 && S_ISCHR(st.st_mode);
}

bool is_symlink(const std::string &p) {
  struct stat st;
  return lstat(p.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

}  // namespace

TEST(CountSink, AnUpstreamErrorMakesTheSummaryIncompleteAlthoughEosFollows) {
  // Before: an element failing at frame 10 of 30 gave "complete": true, "frames": 9 (the
  // source sends EOS after the flow error).
  TempDir dir;
  const SinkRun r = run_until_summary("videotestsrc num-buffers=30 ! identity error-after=10 ! uwcountsink location=" +
                                      dir / "f.jsonl" + " summary-location=" + dir / "s.json");
  EXPECT_NE(r.error, "");
  ASSERT_TRUE(r.summary_posted) << "no uw-summary after the error: the test cannot tell";
  EXPECT_FALSE(r.summary_complete);
  Json s = parse_json(slurp(dir / "s.json"));
  EXPECT_FALSE(s["complete"].b);
  EXPECT_EQ(s["frames"].num, 9);
  EXPECT_EQ(read_lines(dir / "f.jsonl").size(), 9u);
  // The same sink on a run without error is complete.
  const SinkRun ok = run_until_summary("videotestsrc num-buffers=5 ! uwcountsink summary-location=" + dir / "ok.json");
  EXPECT_EQ(ok.error, "");
  EXPECT_TRUE(ok.summary_complete);
  EXPECT_TRUE(parse_json(slurp(dir / "ok.json"))["complete"].b);
}

TEST(CountSink, SummaryOnANullDeviceLeavesTheDeviceInPlace) {
  // Before: summary-location was written as PATH.tmp and rename()d over the device node.
  if (geteuid() != 0) GTEST_SKIP() << "mknod needs root";
  TempDir dir;
  const std::string dev = dir / "null";
  ASSERT_EQ(mknod(dev.c_str(), S_IFCHR | 0666, makedev(1, 3)), 0) << strerror(errno);
  const SinkRun r = run_until_summary("videotestsrc num-buffers=3 ! uwcountsink location=" + dev +
                                      " summary-location=" + dev);
  EXPECT_EQ(r.error, "");
  EXPECT_TRUE(r.summary_complete);
  EXPECT_TRUE(is_char_device(dev));
}

TEST(CountSink, SummaryThroughASymlinkWritesItsTargetAndKeepsTheLink) {
  TempDir dir;
  const std::string link = dir / "latest.json";
  ASSERT_EQ(symlink("run-1.json", link.c_str()), 0);
  std::ofstream(dir / "run-1.json") << "old";
  const SinkRun r = run_until_summary("videotestsrc num-buffers=3 ! uwcountsink summary-location=" + link);
  EXPECT_EQ(r.error, "");
  EXPECT_TRUE(is_symlink(link));
  Json s = parse_json(slurp(dir / "run-1.json"));
  EXPECT_EQ(s["frames"].num, 3);
}

TEST(CountSink, LocationEqualToSummaryLocationIsRefusedAtStart) {
  TempDir dir;
  std::ofstream(dir / "run.json") << "";
  ASSERT_EQ(symlink("run.json", (dir / "alias.json").c_str()), 0);
  for (const std::string &other : {dir / "run.json", dir.path + "/./run.json", dir / "alias.json"}) {
    uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=2 ! uwcountsink location=" + dir / "run.json" +
                                             " summary-location=" + other);
    EXPECT_NE(r.error.find("location and summary-location are the same file"), std::string::npos) << other << ": " << r.error;
  }
  // A new path, spelt two ways.
  uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=2 ! uwcountsink location=" + dir / "new.json" +
                                           " summary-location=" + dir.path + "//new.json");
  EXPECT_NE(r.error.find("the same file"), std::string::npos) << r.error;
}

TEST(CountSink, AFullDiskIsAnErrorForTheLogAndTheSummary) {
  uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=2 ! uwcountsink location=/dev/full");
  EXPECT_NE(r.error.find("No space left on device"), std::string::npos) << r.error;
  // The summary on a full device of its own: the code before this fix replaced the device
  // node by a file (run as root against /dev/full, it broke the machine's /dev/full).
  if (geteuid() != 0) GTEST_SKIP() << "mknod needs root";
  TempDir dir;
  const std::string full = dir / "full";
  ASSERT_EQ(mknod(full.c_str(), S_IFCHR | 0666, makedev(1, 7)), 0) << strerror(errno);
  const SinkRun s = run_until_summary("videotestsrc num-buffers=2 ! uwcountsink summary-location=" + full);
  EXPECT_NE(s.error.find("No space left on device"), std::string::npos) << s.error;
  EXPECT_TRUE(is_char_device(full));
  EXPECT_FALSE(s.summary_complete);  // the summary was not written: not complete
}

TEST(CountSink, AFolderOrAFifoWithoutReaderIsAClearErrorAtStart) {
  TempDir dir;
  uwtest::RunResult r = uwtest::run_launch("videotestsrc num-buffers=2 ! uwcountsink summary-location=" + dir.path);
  EXPECT_NE(r.error.find("is a directory"), std::string::npos) << r.error;
  const std::string fifo = dir / "log.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  uwtest::RunResult f = uwtest::run_launch("videotestsrc num-buffers=2 ! uwcountsink location=" + fifo);
  EXPECT_NE(f.error.find("is a FIFO that no process reads"), std::string::npos) << f.error;
}
