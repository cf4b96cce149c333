/* uwtrack: follows the markers of the newest detection meta across frames, placed after any
 * detector. Maps the frame read-only, in place, holds no buffer and adds no latency (the
 * latency query passes through untouched). Attaches its own UwMarkerMeta (detector
 * "uwtrack") with the accepted detections, the markers decoded again or recovered at their
 * predicted places (flag recovered) and those followed by optical flow (flag tracked);
 * detections it rejects are left out and counted. Sends the upstream quads event with the
 * tracked and predicted quads. Algorithm: uwar::detect::MarkerTracker (lib/core/uwar/detect/tracker.hpp);
 * docs/uwtrack.md. */
#include <algorithm>
#include <map>
#include <optional>
#include <memory>
#include <string>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>

#include "plugin.h"
#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/tracker.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/error.hpp"
#include "uwar/imgproc/gray.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"
#include "uwsettings.h"

GST_DEBUG_CATEGORY_STATIC(uw_track_debug);
#define GST_CAT_DEFAULT uw_track_debug

#define UW_TYPE_TRACK (uw_track_get_type())
G_DECLARE_FINAL_TYPE(UwTrack, uw_track, UW, TRACK, GstBaseTransform)

namespace {

struct Settings {
  std::string board = "none", board_file;
  int max_age = 10;
  bool redetect = true, optical_flow = true, reject_off_board = true;
  double jump_tolerance = 0.5;
  std::string acquire;  /* ArUco dictionary of the board's markers to search for; "" = no search */
  bool post_messages = false;
};

const uw::Table<Settings> &table() {
  /* Changeable in READY, except post-messages. */
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY);
  static const auto &t = *new uw::Table<Settings>{
      uw::string("board", "Board",
          "Board the markers belong to: none, baiae (3x3 DICT_6X6_50, ids 0-8), sheet (3x2, ids 0-5) or file "
          "(board-file). With a board: its missing markers are predicted by its homography and decoded there, "
          "detections off its layout are rejected",
          &Settings::board, rw),
      uw::string("board-file", "Board file", "uwpose board file (one board) for board=file", &Settings::board_file, rw),
      uw::number("max-age", "Max age",
          "Frames a marker missing from detection is carried (re-detected or followed); 0 = no carrying",
          &Settings::max_age, 0, 1000, rw),
      uw::boolean("redetect", "Re-detect",
          "Decode a missing tracked marker at its predicted place with relaxed thresholds", &Settings::redetect, rw),
      uw::boolean("optical-flow", "Optical flow",
          "Follow a missing marker's corners by pyramidal Lucas-Kanade optical flow (flag tracked)",
          &Settings::optical_flow, rw),
      uw::boolean("reject-off-board", "Reject off board",
          "With a board: reject detections of ids that are not on it", &Settings::reject_off_board, rw),
      uw::number("jump-tolerance", "Jump tolerance",
          "Reject a detection whose motion differs from the median motion of the other followed markers by "
          "more than this many marker sides (needs 3 followed)", &Settings::jump_tolerance, 0, 100, rw),
      uw::string("acquire", "Acquire",
          "ArUco dictionary of the board's markers (e.g. DICT_6X6_50) to search the frame for at relaxed "
          "thresholds (uwaruco's with threshold-constant 2) while the board is not followed; its markers are "
          "taken only when 3 or more of the board's fit its layout; empty = no search (needs a board)",
          &Settings::acquire, rw),
      uw::boolean("post-messages", "Post messages",
          "Post a 'uw-markers' element message per frame with rejected, tracked, recovered, predicted and "
          "corrected counts",
          &Settings::post_messages, (GParamFlags) (rw | GST_PARAM_MUTABLE_PLAYING)),
  };
  return t;
}

struct State {
  Settings s;  /* this frame's settings (those changeable only in READY are the start's) */
  std::optional<uwar::pose::Board> board;
  std::map<GQuark, std::unique_ptr<uwar::detect::MarkerTracker>> trackers;  /* per family */
  GstVideoInfo info;
  uwar::imgproc::LazyLuma luma; /* the Y plane, or packed RGB converted where the tracker looks */
  uwar::Markers markers;
  std::vector<uwar::Quad> predicted, family_predicted, no_rejected;
  std::vector<GQuark> families;
  std::vector<UwMarker> output;
  guint64 frame = 0;
};

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  State state;                     /* streaming thread (and start/stop); new after stop */
};

}  // namespace

struct _UwTrack {
  GstBaseTransform parent;
  Private *p;
};

G_DEFINE_TYPE(UwTrack, uw_track, GST_TYPE_BASE_TRANSFORM);

static void uw_track_init(UwTrack *self) {
  self->p = new Private();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
}

static void uw_track_finalize(GObject *object) {
  UwTrack *self = UW_TRACK(object);
  delete self->p;
  G_OBJECT_CLASS(uw_track_parent_class)->finalize(object);
}

static gboolean uw_track_start(GstBaseTransform *trans) {
  UwTrack *self = UW_TRACK(trans);
  State &st = self->p->state;
  self->p->settings.copy(self, st.s);
  const Settings &s = st.s;
  /* docs/errors.md: a missing or unreadable file is RESOURCE/NOT_FOUND or OPEN_READ, settings and file
   * contents RESOURCE/SETTINGS, as every uwar element. */
  if (s.board == "file" && !s.board_file.empty() && !uw_check_input_file(GST_ELEMENT(self), "board-file", s.board_file))
    return FALSE;
  try {
    st.board = uwar::detect::named_board(s.board, s.board_file);
    if (!s.acquire.empty() && !st.board)
      throw uwar::Error("acquire '" + s.acquire + "' needs a board (the board guards what the relaxed search finds)");
    if (!s.acquire.empty()) uwar::detect::aruco_dictionary(s.acquire);  /* an unknown name fails here */
    if (!s.acquire.empty() && st.board && !st.board->family.empty() && st.board->family != s.acquire)
      throw uwar::Error("acquire '" + s.acquire + "' is not the board's dictionary '" + st.board->family +
                        "': the search would never run");
    if (st.board && !st.board->planar)
      throw uwar::Error((s.board == "file" ? "board file '" + s.board_file + "'" : "board '" + s.board + "'") +
                        ": the board is not planar (tracking predicts it with a homography: every corner at z = 0)");
  } catch (const uwar::Error &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (NULL));
    return FALSE;
  }
  return TRUE;
}

static gboolean uw_track_stop(GstBaseTransform *trans) {
  UwTrack *self = UW_TRACK(trans);
  uw::reset(self->p->state);
  return TRUE;
}

static gboolean uw_track_set_caps(GstBaseTransform *trans, GstCaps *incaps, GstCaps *) {
  UwTrack *self = UW_TRACK(trans);
  if (!gst_video_info_from_caps(&self->p->state.info, incaps)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL), ("invalid caps %" GST_PTR_FORMAT, incaps));
    return FALSE;
  }
  return TRUE;
}

static gboolean uw_track_sink_event(GstBaseTransform *trans, GstEvent *event) {
  UwTrack *self = UW_TRACK(trans);
  if (GST_EVENT_TYPE(event) == GST_EVENT_FLUSH_STOP || GST_EVENT_TYPE(event) == GST_EVENT_STREAM_START)
    for (auto &t : self->p->state.trackers) t.second->reset();
  return GST_BASE_TRANSFORM_CLASS(uw_track_parent_class)->sink_event(trans, event);
}

/* The tracker of a family, made at its first frame: with the family's codebook when uwar
 * knows the name (re-detection and recovery), and the board when it is of that family. */
static uwar::detect::MarkerTracker *tracker_for(UwTrack *self, GQuark family) {
  State &st = self->p->state;
  auto it = st.trackers.find(family);
  if (it != st.trackers.end()) return it->second.get();
  const std::string name = g_quark_to_string(family) ? g_quark_to_string(family) : "";
  std::shared_ptr<const uwar::detect::Codebook> book;
  try {
    book = uwar::detect::Codebook::resolve(name, "");
  } catch (const uwar::Error &) {
    GST_WARNING_OBJECT(self, "family '%s' is not a dictionary uwar knows: optical flow only", name.c_str());
  }
  uwar::detect::TrackerParams p;
  p.max_age = st.s.max_age;
  p.redetect = st.s.redetect;
  p.optical_flow = st.s.optical_flow;
  p.reject_off_board = st.s.reject_off_board;
  p.jump_tolerance = st.s.jump_tolerance;
  std::optional<uwar::pose::Board> board;
  if (st.board && book && (st.board->family.empty() || st.board->family == name)) board = st.board;
  auto t = std::make_unique<uwar::detect::MarkerTracker>(p, book, board);
  if (board && !st.s.acquire.empty() && name == st.s.acquire) {
    /* The relaxed search: uwaruco's defaults with a threshold constant of 2 (env2's far
     * board found from frame 58 instead of 108; docs/uwtrack.md). */
    uwar::detect::UwArucoParams ap;
    ap.threshold_constant = 2.0;
    t->set_acquirer(std::make_unique<uwar::detect::UwArucoDetector>(uwar::detect::aruco_dictionary(name), ap));
  }
  uwar::detect::MarkerTracker *raw = t.get();
  st.trackers.emplace(family, std::move(t));
  return raw;
}

static GstFlowReturn uw_track_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  UwTrack *self = UW_TRACK(trans);
  State &st = self->p->state;
  const guint64 t0 = uw_now_us();
  self->p->settings.copy(self, st.s);  /* no allocation: the strings keep their size while running */
  const bool post_messages = st.s.post_messages;

  UwMarkerMeta *in = uw_buffer_get_marker_meta(buf, NULL);
  if (!in) return GST_FLOW_OK;  /* nothing detected upstream: nothing to follow */
  /* The families of this frame's detections, and those tracked so far. */
  std::vector<GQuark> &families = st.families;
  families.clear();
  for (guint i = 0; i < uw_marker_meta_n_markers(in); ++i) {
    const GQuark f = uw_marker_meta_get_marker(in, i)->family;
    if (std::find(families.begin(), families.end(), f) == families.end()) families.push_back(f);
  }
  for (const auto &t : st.trackers)
    if (std::find(families.begin(), families.end(), t.first) == families.end()) families.push_back(t.first);
  if (!st.s.acquire.empty()) {  /* searched for before any detection of its family */
    const GQuark f = g_quark_from_string(st.s.acquire.c_str());
    if (std::find(families.begin(), families.end(), f) == families.end()) families.push_back(f);
  }

  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &st.info, buf, GST_MAP_READ)) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("could not map the video frame"), (NULL));
    return GST_FLOW_ERROR;
  }
  if (uw_format_has_luma_plane(GST_VIDEO_FRAME_FORMAT(&frame))) {
    st.luma.set_plane(uw_plane_view(&frame, 0));
  } else {
    uwar::imgproc::PackedLayout layout;
    if (!uw_packed_layout(&frame.info, &layout)) {
      gst_video_frame_unmap(&frame);
      GST_ELEMENT_ERROR(self, STREAM, FORMAT, ("unsupported format"), (NULL));
      return GST_FLOW_ERROR;
    }
    st.luma.set_packed(uw_plane_view(&frame, 0), layout);
  }
  const cv::Mat &gray = st.luma.mat();
  /* (The meta is added after unmapping: a mapped buffer is not writable.) */
  const gint in_width = in->width, in_height = in->height;
  const guint64 in_frame = in->frame;
  st.output.clear();
  int rejected = 0, tracked = 0, recovered = 0, corrected = 0;
  st.predicted.clear();
  std::vector<uwar::Quad> &predicted = st.family_predicted;
  try {
    for (GQuark family : families) {
      uwar::detect::MarkerTracker *tr = tracker_for(self, family);
      st.markers.clear();
      for (guint i = 0; i < uw_marker_meta_n_markers(in); ++i) {
        const UwMarker *m = uw_marker_meta_get_marker(in, i);
        if (m->family != family) continue;
        uwar::Marker mk;
        mk.id = m->id;
        for (int k = 0; k < 4; ++k) mk.corners[k] = cv::Point2f(m->corners[2 * k], m->corners[2 * k + 1]);
        mk.hamming = m->hamming;
        mk.confidence = m->confidence;
        mk.flags = m->flags;
        st.markers.push_back(mk);
      }
      /* Corners are in pixels of the meta's frame: a meta of another size (a scaled
       * branch) cannot be followed in this frame. */
      if (in_width != gray.cols || in_height != gray.rows) {
        GST_WARNING_OBJECT(self, "meta of %dx%d on a %dx%d frame: passed on untracked", in_width, in_height,
                           gray.cols, gray.rows);
      } else {
        tr->update(st.luma, st.no_rejected, st.markers, &predicted);
        st.predicted.insert(st.predicted.end(), predicted.begin(), predicted.end());
        rejected += tr->stats().rejected;
        tracked += tr->stats().flowed;
        recovered += tr->stats().recovered + tr->stats().redetected + tr->stats().acquired;
        corrected += tr->stats().corrected;
      }
      for (const uwar::Marker &m : st.markers) {
        UwMarker um;
        uw_marker_init(&um);
        um.id = m.id;
        um.family = family;
        for (int k = 0; k < 4; k++) {
          um.corners[2 * k] = m.corners[k].x;
          um.corners[2 * k + 1] = m.corners[k].y;
        }
        um.hamming = m.hamming;
        um.confidence = m.confidence;
        um.flags = m.flags;
        st.output.push_back(um);
      }
    }
  } catch (const std::exception &e) {
    gst_video_frame_unmap(&frame);
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("tracking failed: %s", e.what()), (NULL));
    return GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&frame);
  UwMarkerMeta *out = uw_buffer_add_marker_meta(buf, "uwtrack", in_width, in_height);
  out->frame = in_frame;
  for (const UwMarker &um : st.output) uw_marker_meta_add_marker(out, &um);
  /* (Measured before the upstream event: behind a queue its push waits for the upstream
   * thread, which is no work of ours.) */
  const guint64 elapsed = uw_now_us() - t0;
  out->detect_time_us = elapsed;
  uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), elapsed);

  /* Upstream (uwmbwb): the markers, tracked ones included, and the predicted quads. */
  GstEvent *ev = uw_marker_quads_event_new(out);
  if (!st.predicted.empty()) {
    GstStructure *s = gst_event_writable_structure(ev);
    GValue quads = G_VALUE_INIT, v = G_VALUE_INIT;
    g_value_init(&quads, GST_TYPE_ARRAY);
    g_value_copy(gst_structure_get_value(s, "quads"), &quads);
    g_value_init(&v, G_TYPE_DOUBLE);
    for (const auto &q : st.predicted)
      for (int k = 0; k < 4; ++k) {
        g_value_set_double(&v, q[k].x);
        gst_value_array_append_value(&quads, &v);
        g_value_set_double(&v, q[k].y);
        gst_value_array_append_value(&quads, &v);
      }
    g_value_unset(&v);
    gst_structure_take_value(s, "quads", &quads);
    gst_structure_set(s, "predicted", G_TYPE_INT, (int) st.predicted.size(), NULL);
  }
  gst_pad_push_event(GST_BASE_TRANSFORM_SINK_PAD(trans), ev);
  if (post_messages) {
    GstStructure *s = uw_marker_meta_to_structure(out, buf, &trans->segment);
    gst_structure_set(s, "rejected", G_TYPE_INT, rejected, "tracked", G_TYPE_INT, tracked, "recovered", G_TYPE_INT,
                      recovered, "predicted", G_TYPE_INT, (int) st.predicted.size(), "corrected", G_TYPE_INT,
                      corrected, NULL);
    gst_element_post_message(GST_ELEMENT(self), gst_message_new_element(GST_OBJECT(self), s));
  }
  st.frame++;
  return GST_FLOW_OK;
}

static void uw_track_class_init(UwTrackClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  gobject_class->finalize = uw_track_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_TRACK(o)->p->settings; });
  trans_class->start = GST_DEBUG_FUNCPTR(uw_track_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(uw_track_stop);
  trans_class->set_caps = GST_DEBUG_FUNCPTR(uw_track_set_caps);
  trans_class->sink_event = GST_DEBUG_FUNCPTR(uw_track_sink_event);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(uw_track_transform_ip);
  trans_class->passthrough_on_same_caps = FALSE;
  trans_class->transform_ip_on_passthrough = FALSE;

  uw_add_video_pad_templates(element_class, UW_LUMA_FORMATS ", " UW_PACKED_RGB_FORMATS);
  gst_element_class_set_static_metadata(element_class, "uwar marker tracker", "Filter/Analyzer/Video",
      "Follows detected markers across frames: re-detection at predicted places, board-aware recovery, "
      "optical flow, rejection of inconsistent detections",
      "uwar developers");
  GST_DEBUG_CATEGORY_INIT(uw_track_debug, "uwtrack", 0, "uwar marker tracking");
}

GST_ELEMENT_REGISTER_DEFINE(uwtrack, "uwtrack", GST_RANK_NONE, UW_TYPE_TRACK);
