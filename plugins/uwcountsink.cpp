/* uwcountsink: the scoring sink. Logs one JSON line per frame (the newest detection
 * meta, pose where known, per-element times), matches detections to the truth meta
 * when there is one (uwar::score, lib/core), and at EOS posts a "uw-summary" element
 * message and writes the summary JSON. A run stopped without EOS still writes its
 * summary, marked "complete": false. See docs/uwcountsink.md. */
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <unistd.h>
#include <utility>
#include <vector>

#include <gst/base/gstbasesink.h>
#include <opencv2/calib3d.hpp>

#include "plugin.h"
#include "uwsettings.h"
#include "uwar/io/files.hpp"
#include "uwar/score/match.hpp"
#include "uwar/uwarmeta.h"

GST_DEBUG_CATEGORY_STATIC(uw_count_sink_debug);
#define GST_CAT_DEFAULT uw_count_sink_debug

#define UW_TYPE_COUNT_SINK (uw_count_sink_get_type())
G_DECLARE_FINAL_TYPE(UwCountSink, uw_count_sink, UW, COUNT_SINK, GstBaseSink)

namespace {

struct Settings {
  std::string location, summary_location, detector;
  double match_distance = 5.0;
};

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY);
  static const auto &t = *new uw::Table<Settings>{
      uw::string("location", "Location", "File receiving one JSON line per frame (flushed per line); empty: no log",
                 &Settings::location, rw),
      uw::string("summary-location", "Summary location",
                 "File receiving the summary JSON at EOS or when stopped early; empty: message only",
                 &Settings::summary_location, rw),
      uw::number("match-distance", "Match distance",
                 "Largest mean corner distance (pixels) at which a detection matches a truth marker of "
                 "the same family and id", &Settings::match_distance, 0, 10000, rw),
      uw::string("detector", "Detector",
                 "Score only the marker meta of this detector (element factory name, e.g. arucodetect); "
                 "empty: the newest detection meta of any detector", &Settings::detector, rw),
  };
  return t;
}

/* Minimal JSON writer appending to a reused string. */
void json_string(std::string &out, const char *s) {
  out += '"';
  for (; s && *s; ++s) {
    const unsigned char c = (unsigned char) *s;
    if (c == '"' || c == '\\') out += '\\', out += (char) c;
    else if (c < 0x20) {
      char buf[8];
      snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else out += (char) c;
  }
  out += '"';
}

void json_number(std::string &out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  snprintf(buf, sizeof buf, "%.9g", v);
  out += buf;
}

void json_uint(std::string &out, unsigned long long v) {
  char buf[24];
  snprintf(buf, sizeof buf, "%llu", v);
  out += buf;
}

template <typename T>
void json_array(std::string &out, const T *v, int n) {
  out += '[';
  for (int i = 0; i < n; ++i) {
    if (i) out += ',';
    json_number(out, (double) v[i]);
  }
  out += ']';
}

/* AR metrics (docs/uwcountsink.md): the target's pose against the truth camera. */
constexpr double kArMaxRotationDeg = 2.0, kArMaxDistanceRate = 0.02;
constexpr double kFalseRotationDeg = 5.0, kFalseDistanceRate = 0.05;

struct ArTotals {
  guint64 frames = 0;        /* frames with at least one visible truth marker */
  guint64 pose_frames = 0;   /* of those, with a target pose */
  guint64 available = 0;     /* of those, with the pose within 2 deg and 2 % of the distance */
  guint64 false_pose = 0;    /* frames with a pose off by more than 5 deg or 5 % */
  double jitter_sq = 0;      /* frame-to-frame rotation error, squared degrees */
  guint64 jitter_pairs = 0;
  bool have_prev = false;
  cv::Matx33d prev_est, prev_true;
  guint64 tracked_tp = 0, tracked_fp = 0, recovered_tp = 0, recovered_fp = 0;
};

double rotation_deg(const cv::Matx33d &r) {
  const double c = std::max(-1.0, std::min(1.0, (r(0, 0) + r(1, 1) + r(2, 2) - 1) / 2));
  return std::acos(c) * 180.0 / M_PI;
}

struct ElementTime {
  guint64 total_us = 0, frames = 0;
};

/* Streaming-thread state, new at init and after stop. */
struct State {
  Settings s;          /* copied at start: the files and filter are fixed while running */
  uwar::io::OutputFile log;
  std::string line;    /* reused per frame */
  std::vector<uwar::score::Quad> truth, detections;
  uwar::score::FrameMatch match;
  uwar::score::ScoreTotals totals;
  bool any_truth = false;
  ArTotals ar;
  guint64 frames = 0, markers = 0;
  std::map<std::pair<std::string, int>, guint64> per_id;
  std::vector<std::pair<GQuark, ElementTime>> times; /* pipeline order */
  bool got_eos = false, summary_written = false, failed = false;
  /* detector set: frames carrying its meta, frames carrying only other detectors', and the
   * first of those others' name (a misspelt name would otherwise score nothing silently). */
  guint64 named_frames = 0, other_frames = 0;
  std::string others;
  /* Set from the bus (any thread) when an element of the pipeline posts an error. */
  struct ErrorWatch *watch = nullptr;
  GstBus *bus = nullptr;
  gulong watch_id = 0;
};

/* Shared by the sink and its bus handler (whose closure may outlive a disconnect that races
 * with an emission in another thread): refcounted. */
struct ErrorWatch {
  gint refs = 2;
  gint error = 0;
};

void error_watch_unref(gpointer data, GClosure *) {
  auto *w = static_cast<ErrorWatch *>(data);
  if (g_atomic_int_dec_and_test(&w->refs)) delete w;
}

void on_bus_error(GstBus *, GstMessage *, gpointer data) {
  g_atomic_int_set(&static_cast<ErrorWatch *>(data)->error, 1);
}

/* An error anywhere in the pipeline (an upstream element failing mid-stream, after which
 * the source sends EOS) makes the run incomplete: watched on the top-level bus, where every
 * element's messages arrive, in the posting thread (before that thread sends EOS on). */
void watch_errors(GstElement *sink, State &st) {
  GstObject *top = GST_OBJECT(gst_object_ref(sink));
  while (GstObject *parent = gst_object_get_parent(top)) {
    gst_object_unref(top);
    top = parent;
  }
  st.bus = gst_element_get_bus(GST_ELEMENT(top));
  gst_object_unref(top);
  st.watch = new ErrorWatch();
  if (!st.bus) {
    st.watch->refs = 1;
    return;
  }
  gst_bus_enable_sync_message_emission(st.bus);
  st.watch_id = g_signal_connect_data(st.bus, "sync-message::error", G_CALLBACK(on_bus_error), st.watch,
                                      error_watch_unref, (GConnectFlags) 0);
}

void unwatch_errors(State &st) {
  if (st.bus) {
    g_signal_handler_disconnect(st.bus, st.watch_id);
    gst_bus_disable_sync_message_emission(st.bus);
    gst_object_unref(st.bus);
    st.bus = nullptr;
    st.watch_id = 0;
  }
  if (st.watch) error_watch_unref(st.watch, nullptr);
  st.watch = nullptr;
}

bool pipeline_failed(const State &st) { return st.watch && g_atomic_int_get(&st.watch->error); }

}  // namespace

namespace {
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  State state;                     /* streaming thread and state changes */
};
}  // namespace

struct _UwCountSink {
  GstBaseSink parent;
  Private *p;
};

G_DEFINE_TYPE(UwCountSink, uw_count_sink, GST_TYPE_BASE_SINK);

static void uw_count_sink_init(UwCountSink *self) {
  self->p = new Private();
  gst_base_sink_set_sync(GST_BASE_SINK(self), FALSE);
}

static void uw_count_sink_finalize(GObject *object) {
  UwCountSink *self = UW_COUNT_SINK(object);
  unwatch_errors(self->p->state);
  delete self->p;
  G_OBJECT_CLASS(uw_count_sink_parent_class)->finalize(object);
}

static gboolean uw_count_sink_start(GstBaseSink *sink) {
  UwCountSink *self = UW_COUNT_SINK(sink);
  State &st = self->p->state;
  self->p->settings.copy(self, st.s);
  /* Files follow uwar/io/files.hpp: a symlink's target is written, a device or FIFO written
   * through, a folder, block device or socket refused. */
  if (!st.s.location.empty() && !st.s.summary_location.empty() &&
      uwar::io::same_output_file(st.s.location, st.s.summary_location)) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
        ("location and summary-location are the same file (\"%s\", \"%s\"): the summary would replace the log",
         st.s.location.c_str(), st.s.summary_location.c_str()), (NULL));
    return FALSE;
  }
  try {
    /* The summary is written at the end (atomically): now only check that it can be. */
    if (!st.s.summary_location.empty()) uwar::io::resolve_output(st.s.summary_location, "summary-location", true);
    if (!st.s.location.empty()) st.log.open(st.s.location, "location");
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, OPEN_WRITE, ("%s", e.what()), (NULL));
    st.log.close_quietly();
    return FALSE;
  }
  watch_errors(GST_ELEMENT(self), st);
  return TRUE;
}

static void fill_quads(UwMarkerMeta *meta, std::vector<uwar::score::Quad> &out) {
  out.clear();
  if (!meta) return;
  for (guint i = 0; i < uw_marker_meta_n_markers(meta); ++i) {
    const UwMarker *m = uw_marker_meta_get_marker(meta, i);
    uwar::score::Quad q;
    q.family = uw_marker_family(m) ? uw_marker_family(m) : "";
    q.id = m->id;
    memcpy(q.corners, m->corners, sizeof q.corners);
    out.push_back(q);
  }
}

static void append_marker(std::string &l, const UwMarker *m) {
  l += "{\"family\":";
  json_string(l, uw_marker_family(m));
  l += ",\"id\":";
  l += std::to_string(m->id);
  l += ",\"corners\":";
  json_array(l, m->corners, 8);
  l += ",\"hamming\":";
  l += std::to_string(m->hamming);
  l += ",\"confidence\":";
  json_number(l, m->confidence);
  if (m->flags & UW_MARKER_FLAG_TRACKED) l += ",\"tracked\":true";
  if (m->flags & UW_MARKER_FLAG_RECOVERED) l += ",\"recovered\":true";
  l += ",\"has_pose\":";
  l += m->has_pose ? "true" : "false";
  if (m->has_pose) {
    l += ",\"rvec\":";
    json_array(l, m->rvec, 3);
    l += ",\"tvec\":";
    json_array(l, m->tvec, 3);
    l += ",\"reprojection_error\":";
    json_number(l, m->reprojection_error);
  }
  if (m->board_id >= 0) l += ",\"board_id\":" + std::to_string(m->board_id);
}

/* The target's pose in the frame: the board pose of most markers, else (a one-marker target)
 * the pose of the detected marker of the truth's only id. Board and marker frames are X
 * right, Y up, Z out of the print; the truth's target frame is X right, Y down, Z into it:
 * R_target = R_board * diag(1, -1, -1). */
static bool target_pose(UwMarkerMeta *det, UwMarkerMeta *truth, cv::Matx33d &r, cv::Vec3d &t,
                        int *n_markers) {
  *n_markers = 1;
  if (!det) return false;
  const double *rv = nullptr, *tv = nullptr;
  int best = -1;
  for (guint i = 0; i < det->boards->len; ++i) {
    const UwBoardPose &b = g_array_index(det->boards, UwBoardPose, i);
    if (b.n_markers > best) best = b.n_markers, rv = b.rvec, tv = b.tvec;
  }
  if (!rv && uw_marker_meta_n_markers(truth) == 1) {
    const UwMarker *tm = uw_marker_meta_get_marker(truth, 0);
    for (guint i = 0; i < uw_marker_meta_n_markers(det); ++i) {
      const UwMarker *m = uw_marker_meta_get_marker(det, i);
      if (m->has_pose && m->id == tm->id && m->family == tm->family) {
        rv = m->rvec, tv = m->tvec;
        break;
      }
    }
  }
  if (rv && best >= 0) *n_markers = best;
  if (!rv) return false;
  cv::Rodrigues(cv::Vec3d(rv[0], rv[1], rv[2]), r);
  r = r * cv::Matx33d(1, 0, 0, 0, -1, 0, 0, 0, -1);
  t = cv::Vec3d(tv[0], tv[1], tv[2]);
  return true;
}

/* Scores the frame's AR pose (ArTotals); appends its "ar" object to the line. */
static void score_ar(State &st, UwMarkerMeta *det, UwMarkerMeta *truth, std::string &l) {
  ArTotals &a = st.ar;
  bool visible = false;
  for (guint i = 0; i < uw_marker_meta_n_markers(truth); ++i)
    visible = visible || uw_marker_meta_get_marker(truth, i)->visible_fraction > 0;
  if (visible) a.frames++;
  cv::Matx33d r_est, r_true;
  cv::Vec3d t_est;
  int n_markers = 0;
  const bool posed = truth->has_camera && target_pose(det, truth, r_est, t_est, &n_markers);
  if (!posed) {
    a.have_prev = false;
    return;
  }
  cv::Rodrigues(cv::Vec3d(truth->camera_rvec), r_true);
  const cv::Vec3d t_true(truth->camera_tvec);
  const double rot = rotation_deg(r_est.t() * r_true);
  const double dist = cv::norm(t_est - t_true) / std::max(1e-9, cv::norm(t_true));
  const bool ok = rot <= kArMaxRotationDeg && dist <= kArMaxDistanceRate;
  const bool wrong = rot > kFalseRotationDeg || dist > kFalseDistanceRate;
  if (visible) {
    a.pose_frames++;
    a.available += ok;
  }
  a.false_pose += wrong;
  double jitter = -1;
  if (a.have_prev) {
    /* The estimate's frame-to-frame rotation against the truth's: noise, not motion. */
    jitter = rotation_deg((r_est * a.prev_est.t()).t() * (r_true * a.prev_true.t()));
    a.jitter_sq += jitter * jitter;
    a.jitter_pairs++;
  }
  a.have_prev = true;
  a.prev_est = r_est;
  a.prev_true = r_true;
  l += ",\"ar\":{\"rotation_error_deg\":";
  json_number(l, rot);
  l += ",\"distance_error\":";
  json_number(l, dist);
  l += ",\"pose_markers\":";
  l += std::to_string(n_markers);
  l += ",\"available\":";
  l += ok && visible ? "true" : "false";
  l += ",\"false_pose\":";
  l += wrong ? "true" : "false";
  l += ",\"jitter_deg\":";
  if (jitter >= 0) json_number(l, jitter);
  else l += "null";
  l += '}';
}

static GstFlowReturn uw_count_sink_render(GstBaseSink *sink, GstBuffer *buf) {
  UwCountSink *self = UW_COUNT_SINK(sink);
  State &st = self->p->state;
  UwMarkerMeta *det = uw_buffer_get_marker_meta(buf, st.s.detector.empty() ? nullptr : st.s.detector.c_str());
  UwMarkerMeta *truth = uw_buffer_get_truth_meta(buf);
  if (!st.s.detector.empty()) {
    if (det) {
      ++st.named_frames;
    } else if (UwMarkerMeta *any = uw_buffer_get_marker_meta(buf, nullptr)) {
      if (st.other_frames++ == 0) st.others = uw_marker_meta_detector(any);  /* once: no per-frame copy */
    }
  }
  fill_quads(det, st.detections);
  if (truth) {
    fill_quads(truth, st.truth);
    uwar::score::match_frame(st.truth, st.detections, st.s.match_distance, st.match);
    st.totals.add(st.match);
    st.any_truth = true;
    /* Tracked and recovered markers are detections; also counted apart. */
    for (guint i = 0; det && i < uw_marker_meta_n_markers(det); ++i) {
      const guint f = uw_marker_meta_get_marker(det, i)->flags;
      const bool tp = st.match.detection_to_truth[i] >= 0;
      if (f & UW_MARKER_FLAG_TRACKED) (tp ? st.ar.tracked_tp : st.ar.tracked_fp)++;
      else if (f & UW_MARKER_FLAG_RECOVERED) (tp ? st.ar.recovered_tp : st.ar.recovered_fp)++;
    }
  }

  std::string &l = st.line;
  l.clear();
  l += "{\"frame\":";
  json_uint(l, st.frames);
  l += ",\"pts\":";
  if (GST_BUFFER_PTS_IS_VALID(buf)) json_uint(l, GST_BUFFER_PTS(buf));
  else l += "null";
  l += ",\"detector\":";
  if (det) json_string(l, uw_marker_meta_detector(det));
  else l += "null";
  l += ",\"markers\":[";
  const guint n = det ? uw_marker_meta_n_markers(det) : 0;
  for (guint i = 0; i < n; ++i) {
    const UwMarker *m = uw_marker_meta_get_marker(det, i);
    if (i) l += ',';
    append_marker(l, m);
    if (truth) {
      const int t = st.match.detection_to_truth[i];
      l += ",\"match\":";
      l += t >= 0 ? "true" : "false";
    }
    l += '}';
    st.per_id[{uw_marker_family(m) ? uw_marker_family(m) : "", m->id}]++;
  }
  st.markers += n;
  l += "],\"times_us\":{";
  if (UwTimingMeta *tm = uw_buffer_get_timing_meta(buf)) {
    for (guint i = 0; i < tm->entries->len; ++i) {
      const UwTiming &e = g_array_index(tm->entries, UwTiming, i);
      if (i) l += ',';
      json_string(l, g_quark_to_string(e.element));
      l += ':';
      json_uint(l, e.time_us);
      auto it = st.times.begin();
      while (it != st.times.end() && it->first != e.element) ++it;
      if (it == st.times.end()) it = st.times.insert(st.times.end(), {e.element, ElementTime{}});
      it->second.total_us += e.time_us;
      it->second.frames++;
    }
  }
  l += '}';
  if (truth) {
    l += ",\"truth\":{\"tp\":";
    json_uint(l, st.match.tp);
    l += ",\"fp\":";
    json_uint(l, st.match.fp);
    l += ",\"misses\":";
    json_uint(l, st.match.misses);
    l += ",\"markers\":[";
    for (guint i = 0; i < uw_marker_meta_n_markers(truth); ++i) {
      const UwMarker *m = uw_marker_meta_get_marker(truth, i);
      if (i) l += ',';
      l += "{\"family\":";
      json_string(l, uw_marker_family(m));
      l += ",\"id\":" + std::to_string(m->id) + ",\"corners\":";
      json_array(l, m->corners, 8);
      l += ",\"size_px\":";
      json_number(l, uwar::score::quad_size_px(st.truth[i]));
      l += ",\"visible_fraction\":";
      json_number(l, m->visible_fraction);
      l += ",\"distance\":";
      json_number(l, m->distance);
      l += ",\"found\":";
      l += st.match.truth_to_detection[i] >= 0 ? "true" : "false";
      l += ",\"corner_error\":";
      if (st.match.truth_to_detection[i] >= 0) json_number(l, st.match.truth_error[i]);
      else l += "null";
      l += '}';
    }
    l += ']';
    score_ar(st, det, truth, l);
    l += '}';
  }
  l += "}\n";
  st.frames++;
  if (st.log.is_open()) {
    try {
      st.log.write(l);
    } catch (const std::exception &e) {
      GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("%s", e.what()), (NULL));
      st.log.close_quietly();
      st.failed = true;
      return GST_FLOW_ERROR;
    }
  }
  return GST_FLOW_OK;
}

/* The summary as JSON, and as the uw-summary message structure. */
static std::string summary_json(const State &st, bool complete) {
  std::string j = "{\"complete\":";
  j += complete ? "true" : "false";
  j += ",\"frames\":";
  json_uint(j, st.frames);
  j += ",\"markers_found\":";
  json_uint(j, st.markers);
  j += ",\"markers_per_frame\":";
  json_number(j, st.frames ? (double) st.markers / st.frames : 0.0);
  j += ",\"per_id\":[";
  bool first = true;
  for (const auto &[key, count] : st.per_id) {
    if (!first) j += ',';
    first = false;
    j += "{\"family\":";
    json_string(j, key.first.c_str());
    j += ",\"id\":" + std::to_string(key.second) + ",\"count\":";
    json_uint(j, count);
    j += '}';
  }
  j += "],\"mean_ms\":{";
  double total_ms = 0;
  for (size_t i = 0; i < st.times.size(); ++i) {
    const ElementTime &t = st.times[i].second;
    const double ms = t.frames ? t.total_us / 1000.0 / t.frames : 0.0;
    total_ms += st.frames ? t.total_us / 1000.0 / st.frames : 0.0;
    if (i) j += ',';
    json_string(j, g_quark_to_string(st.times[i].first));
    j += ':';
    json_number(j, ms);
  }
  j += "},\"ms_per_frame\":";
  json_number(j, total_ms);
  j += ",\"has_truth\":";
  j += st.any_truth ? "true" : "false";
  if (st.any_truth) {
    j += ",\"match_distance\":";
    json_number(j, st.s.match_distance);
    j += ",\"tp\":";
    json_uint(j, st.totals.tp);
    j += ",\"fp\":";
    json_uint(j, st.totals.fp);
    j += ",\"misses\":";
    json_uint(j, st.totals.misses);
    j += ",\"recall\":";
    json_number(j, st.totals.recall());
    j += ",\"precision\":";
    json_number(j, st.totals.precision());
    j += ",\"corner_rmse\":";
    json_number(j, st.totals.corner_rmse());
    const ArTotals &a = st.ar;
    j += ",\"tracked_tp\":";
    json_uint(j, a.tracked_tp);
    j += ",\"tracked_fp\":";
    json_uint(j, a.tracked_fp);
    j += ",\"recovered_tp\":";
    json_uint(j, a.recovered_tp);
    j += ",\"recovered_fp\":";
    json_uint(j, a.recovered_fp);
    j += ",\"ar_frames\":";
    json_uint(j, a.frames);
    j += ",\"pose_frames\":";
    json_uint(j, a.pose_frames);
    j += ",\"ar_available_frames\":";
    json_uint(j, a.available);
    j += ",\"ar_availability\":";
    json_number(j, a.frames ? (double) a.available / a.frames : 0.0);
    j += ",\"false_pose_frames\":";
    json_uint(j, a.false_pose);
    j += ",\"pose_jitter_deg\":";
    json_number(j, a.jitter_pairs ? std::sqrt(a.jitter_sq / a.jitter_pairs) : 0.0);
    j += ",\"jitter_pairs\":";
    json_uint(j, a.jitter_pairs);
  }
  j += "}\n";
  return j;
}

static GstStructure *summary_structure(const State &st, bool complete, const std::string &json) {
  GstStructure *s = gst_structure_new("uw-summary", "complete", G_TYPE_BOOLEAN, complete,
      "frames", G_TYPE_UINT64, st.frames, "markers-found", G_TYPE_UINT64, st.markers,
      "has-truth", G_TYPE_BOOLEAN, st.any_truth, "json", G_TYPE_STRING, json.c_str(), NULL);
  GValue fams = G_VALUE_INIT, ids = G_VALUE_INIT, counts = G_VALUE_INIT, v = G_VALUE_INIT;
  gst_value_array_init(&fams, st.per_id.size());
  gst_value_array_init(&ids, st.per_id.size());
  gst_value_array_init(&counts, st.per_id.size());
  for (const auto &[key, count] : st.per_id) {
    g_value_init(&v, G_TYPE_STRING);
    g_value_set_string(&v, key.first.c_str());
    gst_value_array_append_and_take_value(&fams, &v);
    g_value_init(&v, G_TYPE_INT);
    g_value_set_int(&v, key.second);
    gst_value_array_append_and_take_value(&ids, &v);
    g_value_init(&v, G_TYPE_UINT64);
    g_value_set_uint64(&v, count);
    gst_value_array_append_and_take_value(&counts, &v);
  }
  gst_structure_take_value(s, "id-families", &fams);
  gst_structure_take_value(s, "ids", &ids);
  gst_structure_take_value(s, "id-counts", &counts);
  GValue names = G_VALUE_INIT, ms = G_VALUE_INIT;
  gst_value_array_init(&names, st.times.size());
  gst_value_array_init(&ms, st.times.size());
  for (const auto &[quark, t] : st.times) {
    g_value_init(&v, G_TYPE_STRING);
    g_value_set_string(&v, g_quark_to_string(quark));
    gst_value_array_append_and_take_value(&names, &v);
    g_value_init(&v, G_TYPE_DOUBLE);
    g_value_set_double(&v, t.frames ? t.total_us / 1000.0 / t.frames : 0.0);
    gst_value_array_append_and_take_value(&ms, &v);
  }
  gst_structure_take_value(s, "elements", &names);
  gst_structure_take_value(s, "mean-ms", &ms);
  if (st.any_truth)
    gst_structure_set(s, "tp", G_TYPE_UINT64, (guint64) st.totals.tp, "fp", G_TYPE_UINT64,
        (guint64) st.totals.fp, "misses", G_TYPE_UINT64, (guint64) st.totals.misses, "recall",
        G_TYPE_DOUBLE, st.totals.recall(), "precision", G_TYPE_DOUBLE, st.totals.precision(),
        "corner-rmse", G_TYPE_DOUBLE, st.totals.corner_rmse(), "ar-availability", G_TYPE_DOUBLE,
        st.ar.frames ? (double) st.ar.available / st.ar.frames : 0.0, "false-pose-frames", G_TYPE_UINT64,
        st.ar.false_pose, "pose-jitter-deg", G_TYPE_DOUBLE,
        st.ar.jitter_pairs ? std::sqrt(st.ar.jitter_sq / st.ar.jitter_pairs) : 0.0, NULL);
  return s;
}

/* Writes summary-location: a regular file atomically (a reader never sees half a file), a
 * symlink's target, a device or FIFO through (uwar/io/files.hpp). */
static bool write_summary(UwCountSink *self, const std::string &json) {
  State &st = self->p->state;
  st.summary_written = true;
  if (st.s.summary_location.empty()) return true;
  try {
    uwar::io::write_file_replacing(st.s.summary_location, "summary-location", json);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("%s", e.what()), (NULL));
    return false;
  }
  return true;
}

/* detector names no detector of the stream: said once, when the run ends. */
static void warn_unmatched_detector(UwCountSink *self) {
  State &st = self->p->state;
  if (st.s.detector.empty() || st.named_frames > 0 || st.other_frames == 0) return;
  GST_ELEMENT_WARNING(self, STREAM, WRONG_TYPE,
      ("detector '%s': none of the %" G_GUINT64_FORMAT " frames carried its markers; the first frame's newest detection came from "
       "%s (detector is an element factory name, e.g. arucodetect)", st.s.detector.c_str(), st.frames,
       st.others.c_str()), (NULL));
  st.other_frames = 0;
}

static gboolean uw_count_sink_event(GstBaseSink *sink, GstEvent *event) {
  UwCountSink *self = UW_COUNT_SINK(sink);
  State &st = self->p->state;
  if (GST_EVENT_TYPE(event) == GST_EVENT_EOS && !st.summary_written) {
    st.got_eos = true;
    warn_unmatched_detector(self);
    /* Complete only when the stream ended with EOS and nothing failed: an upstream error
     * also ends in EOS (a source sends it after a flow error). */
    bool complete = !st.failed && !pipeline_failed(st);
    std::string json = summary_json(st, complete);
    if (!write_summary(self, json) && complete) json = summary_json(st, complete = false);
    /* Posted here, before chaining up: the base class posts EOS after this returns. */
    gst_element_post_message(GST_ELEMENT(self),
        gst_message_new_element(GST_OBJECT(self), summary_structure(st, complete, json)));
  }
  return GST_BASE_SINK_CLASS(uw_count_sink_parent_class)->event(sink, event);
}

static gboolean uw_count_sink_stop(GstBaseSink *sink) {
  UwCountSink *self = UW_COUNT_SINK(sink);
  State &st = self->p->state;
  /* Stopped without EOS (an error, or set to READY/NULL early): keep what was scored. */
  if (!st.summary_written) {
    warn_unmatched_detector(self);
    const std::string json = summary_json(st, false);
    write_summary(self, json);
  }
  unwatch_errors(st);
  if (st.log.is_open()) {
    try {
      st.log.close();
    } catch (const std::exception &e) {
      GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("%s", e.what()), (NULL));
    }
  }
  uw::reset(st);
  return TRUE;
}

static void uw_count_sink_class_init(UwCountSinkClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseSinkClass *sink_class = GST_BASE_SINK_CLASS(klass);
  gobject_class->finalize = uw_count_sink_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_COUNT_SINK(o)->p->settings; });
  sink_class->start = uw_count_sink_start;
  sink_class->stop = uw_count_sink_stop;
  sink_class->render = uw_count_sink_render;
  sink_class->event = uw_count_sink_event;

  gst_element_class_add_pad_template(element_class,
      gst_pad_template_new("sink", GST_PAD_SINK, GST_PAD_ALWAYS, gst_caps_new_any()));
  gst_element_class_set_static_metadata(element_class, "uwar marker counter and scorer",
      "Sink/Analyzer/Video",
      "Logs the markers of every frame as JSON lines, scores them against ground truth when "
      "present and posts a uw-summary message at EOS",
      "uwar developers");
  GST_DEBUG_CATEGORY_INIT(uw_count_sink_debug, "uwcountsink", 0, "uwar marker counter");
}

GST_ELEMENT_REGISTER_DEFINE(uwcountsink, "uwcountsink", GST_RANK_NONE, UW_TYPE_COUNT_SINK);
