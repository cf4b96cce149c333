/* uwpose: camera pose of every detected marker and board, from the newest detection
 * UwMarkerMeta on the buffer. Never touches pixels (nothing is mapped): it fills the
 * markers' pose fields, appends UwBoardPose entries, and records the camera it used in the
 * meta so uwoverlay can project without a calibration of its own.
 * Algorithms: uwar::pose::PoseEstimator, uwar::pose::load_calibration, uwar boards (lib/core/uwar/pose). */
#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <string>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>

#include "plugin.h"
#include "uwar/error.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/pose/pose_estimator.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"
#include "uwsettings.h"

GST_DEBUG_CATEGORY_STATIC(uw_pose_debug);
#define GST_CAT_DEFAULT uw_pose_debug

#define UW_TYPE_POSE (uw_pose_get_type())
G_DECLARE_FINAL_TYPE(UwPose, uw_pose, UW, POSE, GstBaseTransform)

namespace {

constexpr const char *kFromTruth = "from-truth";

struct Settings {
  std::string calibration;
  double fx = 0, fy = 0, cx = -1, cy = -1;
  std::vector<double> distortion;  /* k1, k2, p1, p2, k3; fewer allowed */
  double fov = 0;
  double marker_length = 0.19;
  std::string marker_lengths;
  guint board = 0;  /* UwPoseBoards flags; 0 = none */
  int board_columns = 3, board_rows = 3;
  double board_marker_length = 0.19, board_separation = 0.05;
  int board_first_id = 0;
  std::string board_dictionary;
  std::string board_file;
  double smoothing = 0;
  bool temporal_consistency = true;
  bool post_messages = false;
  double board_max_uncertainty = 2.5;  /* degrees */
  int filter = 0;  /* UwPoseFilter */
  double filter_min_cutoff = uwar::pose::PoseFilterParams().min_cutoff;
  double filter_beta = uwar::pose::PoseFilterParams().beta;
  double filter_rotation_noise = uwar::pose::PoseKalmanParams().rotation_noise;
  double filter_rotation_noise_min = uwar::pose::PoseKalmanParams().rotation_noise_min;
};

enum { UW_POSE_FILTER_NONE = 0, UW_POSE_FILTER_ONE_EURO = 1, UW_POSE_FILTER_KALMAN = 2 };

static GType uw_pose_filter_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {UW_POSE_FILTER_NONE, "No temporal filter", "none"},
      {UW_POSE_FILTER_ONE_EURO, "One-Euro filter on rotation and translation", "one-euro"},
      {UW_POSE_FILTER_KALMAN, "Kalman filter weighted by each pose's covariance from its corners", "kalman"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static("UwPoseFilter", values));
  return type;
}

/* Where the intrinsics come from, decided at start. */
struct CameraSource {
  bool from_truth = false;
  bool have_file = false;       /* calibration file, scaled to the frames */
  uwar::pose::Calibration file;
  bool have_values = false;     /* fx/fy/cx/cy/distortion */
  double fx = 0, fy = 0, cx = -1, cy = -1;
  std::array<double, 5> distortion{};
  double fov = 0;               /* approximate field of view, last resort */
};

struct State {
  Settings s;  /* this frame's settings (those changeable only in READY are the start's) */
  std::unique_ptr<uwar::pose::PoseEstimator> estimator;
  CameraSource source;
  bool warned_no_truth_camera = false;
  bool warned_no_meta = false;
  std::vector<GQuark> board_names;  /* per board of the estimator */
  GstVideoInfo info;                /* negotiated (for the message of a buffer without meta) */
  bool have_info = false;
  guint64 frame = 0;                /* buffers seen since start/flush */
  /* scratch */
  std::vector<uwar::pose::PoseInput> inputs;
  std::vector<uwar::pose::MarkerPose> poses;
  std::vector<uwar::pose::BoardPose> boards;
  int cached_w = -1, cached_h = -1;
  uwar::pose::Calibration cached;  /* camera for the last frame size (file/values/fov) */
};

/* The boards property: a set of choices (gst-launch: board=baiae+grid). */
enum { BOARD_GRID = 1 << 0, BOARD_BAIAE = 1 << 1, BOARD_SHEET = 1 << 2, BOARD_FILE = 1 << 3 };

const GFlagsValue kBoards[] = {
    {0, "No board: single-marker poses only", "none"},
    {BOARD_GRID, "A grid board described by the board-* properties", "grid"},
    {BOARD_BAIAE, "The Baiae board: 3x3 DICT_6X6_50, 0.19 m, 0.05 m gap, ids 0-8", "baiae"},
    {BOARD_SHEET, "The A4 sheet: 3x2 of 0.07 m, 0.01 m gap, ids 0-5", "sheet"},
    {BOARD_FILE, "The boards of board-file", "file"},
    {0, NULL, NULL}};

GType uw_pose_boards_get_type() {
  static GType type = 0;
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_flags_register_static("UwPoseBoards", kBoards));
  return type;
}

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY);
  static const auto &t = *new uw::Table<Settings>{
      uw::string("calibration", "Calibration",
          "Camera calibration: a YAML/XML/JSON file as OpenCV writes it (camera_matrix, distortion_coefficients, "
          "optional image_width/image_height) or a ROS camera_info YAML, scaled to the stream's "
          "resolution; or 'from-truth' to use the truth metadata's camera (uwscenesrc). Empty: use "
          "fx/fy/cx/cy or approximate-fov", &Settings::calibration, rw),
      uw::number("fx", "fx", "Focal length in pixels along x (0 = unset; used when no calibration file)",
          &Settings::fx, 0, 1e6, rw),
      uw::number("fy", "fy", "Focal length in pixels along y (0 = unset)", &Settings::fy, 0, 1e6, rw),
      uw::number("cx", "cx", "Principal point x in pixels (-1 = centre of the frame)", &Settings::cx, -1, 1e6, rw),
      uw::number("cy", "cy", "Principal point y in pixels (-1 = centre of the frame)", &Settings::cy, -1, 1e6, rw),
      uw::doubles("distortion", "Distortion",
          "Distortion coefficients <k1, k2, p1, p2, k3> (fewer allowed; empty: none) for fx/fy or "
          "approximate-fov", &Settings::distortion, "coefficient", "Coefficient", "A distortion coefficient", rw),
      uw::number("approximate-fov", "Approximate field of view",
          "Horizontal field of view in degrees, used (with a warning) when there is no calibration "
          "(0 = unset: the element then refuses to start without a calibration)", &Settings::fov, 0, 179, rw),
      uw::number("marker-length", "Marker length",
          "Side of a single marker's black square in metres", &Settings::marker_length, 1e-4, 100, rw),
      uw::string("marker-lengths", "Marker lengths",
          "Per-id marker lengths in metres, 'id:length,...' e.g. '0:0.19,7:0.15'; others use marker-length",
          &Settings::marker_lengths, rw),
      uw::flag_set("board", "Boards",
          "Boards to solve, e.g. baiae or baiae+grid: none, grid (board-* properties), baiae, sheet, "
          "file (board-file)", &Settings::board, uw_pose_boards_get_type, rw),
      uw::number("board-columns", "Board columns", "Markers per row of the grid board", &Settings::board_columns,
          1, 100, rw),
      uw::number("board-rows", "Board rows", "Rows of the grid board", &Settings::board_rows, 1, 100, rw),
      uw::number("board-marker-length", "Board marker length", "Marker side of the grid board (m)",
          &Settings::board_marker_length, 1e-4, 100, rw),
      uw::number("board-separation", "Board separation", "Gap between the grid board's markers (m)",
          &Settings::board_separation, 0, 100, rw),
      uw::number("board-first-id", "Board first id",
          "Id of the grid board's top-left marker; ids run row by row", &Settings::board_first_id, 0, 1000000, rw),
      uw::string("board-dictionary", "Board dictionary",
          "Family the grid board's markers must be reported under (e.g. DICT_6X6_50); empty = any",
          &Settings::board_dictionary, rw),
      uw::string("board-file", "Board file",
          "YAML board file (see docs/uwpose.md): each marker's id and 4 corners in board coordinates, "
          "metres; may hold several boards", &Settings::board_file, rw),
      uw::number("smoothing", "Smoothing",
          "Temporal smoothing: weight of the previous pose, 0 = off; large jumps are followed at once",
          &Settings::smoothing, 0, 0.99, rw),
      uw::boolean("temporal-consistency", "Temporal consistency",
          "When both solutions of a marker's planar ambiguity fit, take the one nearer the previous "
          "frame's rotation (otherwise the lower reprojection error always wins)",
          &Settings::temporal_consistency, rw),
      uw::number("board-max-uncertainty", "Board maximum uncertainty",
          "A board pose whose rotation its corners pin worse than this (one standard deviation of the worst "
          "direction, degrees; with filter=kalman the filtered pose's) is not reported: a far board posed "
          "from one or two small markers is degrees off; 0 = every board pose reported",
          &Settings::board_max_uncertainty, 0, 180, rw),
      uw::enumeration("filter", "Filter",
          "Temporal filter on every pose: none, one-euro (smooths a still view, follows motion within a "
          "frame) or kalman (smooths the directions the corners do not pin, follows the others at once; "
          "see docs/uwpose.md)", &Settings::filter, uw_pose_filter_get_type, rw),
      uw::number("filter-min-cutoff", "Filter minimum cutoff",
          "One-Euro cutoff frequency at rest, Hz (lower: smoother when still)", &Settings::filter_min_cutoff,
          0.01, 100, rw),
      uw::number("filter-beta", "Filter beta",
          "One-Euro speed coefficient, Hz per rad/s (higher: less lag in motion)", &Settings::filter_beta, 0, 1000,
          rw),
      uw::number("filter-rotation-noise", "Filter rotation noise",
          "Kalman filter: spectral density of the rotation's acceleration, rad^2/s^3 (lower: smoother when still, "
          "slower to follow a shaking hand)", &Settings::filter_rotation_noise, 0.0001, 1000, rw),
      uw::number("filter-rotation-noise-min", "Filter rotation noise min",
          "Kalman filter: the rotation noise adapts to the innovations between this and filter-rotation-noise "
          "(lowered while the view is still, raised within frames when the hand moves); at or above "
          "filter-rotation-noise: fixed", &Settings::filter_rotation_noise_min, 0.0001, 1000, rw),
      uw::boolean("post-messages", "Post messages",
          "Post a 'uw-markers' element message per frame with poses and a 'boards' list",
          &Settings::post_messages, (GParamFlags) (rw | GST_PARAM_MUTABLE_PLAYING)),
  };
  return t;
}

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  State state;                     /* streaming thread (and start/stop); new after stop */
};

}  // namespace

struct _UwPose {
  GstBaseTransform parent;
  Private *p;
};

G_DEFINE_TYPE(UwPose, uw_pose, GST_TYPE_BASE_TRANSFORM);

static GstStaticPadTemplate sink_template = GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS,
    GST_STATIC_CAPS("video/x-raw(ANY)"));
static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS,
    GST_STATIC_CAPS("video/x-raw(ANY)"));

static void uw_pose_init(UwPose *self) {
  self->p = new Private();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  /* Not passthrough: the buffer must be writable for its metadata (a shallow copy at most). */
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
}

static void uw_pose_finalize(GObject *object) {
  UwPose *self = UW_POSE(object);
  delete self->p;
  G_OBJECT_CLASS(uw_pose_parent_class)->finalize(object);
}

/* The boards the 'board' flags name. */
static std::vector<uwar::pose::Board> build_boards(const Settings &s) {
  std::vector<uwar::pose::Board> boards;
  if (s.board & BOARD_GRID)
    boards.push_back(uwar::pose::grid_board("grid", s.board_columns, s.board_rows, s.board_marker_length,
                                      s.board_separation, s.board_first_id, s.board_dictionary));
  if (s.board & BOARD_BAIAE) boards.push_back(uwar::pose::preset_board("baiae"));
  if (s.board & BOARD_SHEET) boards.push_back(uwar::pose::preset_board("sheet"));
  if (s.board & BOARD_FILE) {
    if (s.board_file.empty()) throw uwar::Error("board 'file' needs the board-file property");
    for (auto &bf : uwar::pose::load_board_file(s.board_file)) boards.push_back(std::move(bf));
  }
  return boards;
}

static gboolean uw_pose_start(GstBaseTransform *trans) {
  UwPose *self = UW_POSE(trans);
  State &st = self->p->state;
  uw::reset(st);
  self->p->settings.copy(self, st.s);
  const Settings &s = st.s;
  try {
    CameraSource &src = st.source;
    if (s.calibration == kFromTruth) {
      src.from_truth = true;
    } else if (!s.calibration.empty()) {
      if (!uw_check_input_file(GST_ELEMENT(self), "calibration", s.calibration)) return FALSE;
      src.file = uwar::pose::load_calibration(s.calibration);
      src.have_file = true;
    }
    if (s.fx > 0 || s.fy > 0) {
      if (!(s.fx > 0 && s.fy > 0))
        throw uwar::Error("fx and fy must both be set (fx " + std::to_string(s.fx) + ", fy " + std::to_string(s.fy) + ")");
      src.have_values = true;
      src.fx = s.fx;
      src.fy = s.fy;
      src.cx = s.cx;
      src.cy = s.cy;
    }
    /* validated even when unused */
    if (s.distortion.size() > 5)
      throw uwar::Error("distortion has " + std::to_string(s.distortion.size()) +
                        " values: at most 5 (k1, k2, p1, p2, k3)");
    for (size_t i = 0; i < s.distortion.size(); i++) {
      if (!std::isfinite(s.distortion[i]))
        throw uwar::Error("distortion value " + std::to_string(i + 1) + " is not a finite number");
      src.distortion[i] = s.distortion[i];
    }
    src.fov = s.fov;
    if (!src.have_file && !src.have_values && s.fov > 0)
      GST_ELEMENT_WARNING(self, RESOURCE, SETTINGS,
          ("no camera calibration: using approximate-fov=%g degrees; poses are only approximate", s.fov),
          ("set calibration, or fx/fy/cx/cy, for metric accuracy"));
    if (!src.from_truth && !src.have_file && !src.have_values && !(s.fov > 0))
      throw uwar::Error("no camera calibration: set 'calibration' (a file or from-truth), fx/fy, or "
                        "approximate-fov (degrees)");

    uwar::pose::PoseSettings ps;
    ps.marker_length = s.marker_length;
    ps.marker_lengths = uwar::pose::parse_marker_lengths(s.marker_lengths);
    if ((s.board & BOARD_FILE) && !s.board_file.empty() && !uw_check_input_file(GST_ELEMENT(self), "board-file", s.board_file))
      return FALSE;
    uwar::pose::check_family_name(s.board_dictionary, "board-dictionary");  /* a typo would never match */
    ps.boards = build_boards(s);
    ps.smoothing = s.smoothing;
    ps.temporal_consistency = s.temporal_consistency;
    ps.filter = s.filter == UW_POSE_FILTER_ONE_EURO  ? uwar::pose::PoseFilterKind::one_euro
                : s.filter == UW_POSE_FILTER_KALMAN ? uwar::pose::PoseFilterKind::kalman
                                                    : uwar::pose::PoseFilterKind::none;
    ps.board_max_rotation_sigma = s.board_max_uncertainty * CV_PI / 180;
    ps.filter_params.min_cutoff = s.filter_min_cutoff;
    ps.filter_params.beta = s.filter_beta;
    ps.kalman_params.rotation_noise = s.filter_rotation_noise;
    ps.kalman_params.rotation_noise_min = s.filter_rotation_noise_min;
    st.estimator = std::make_unique<uwar::pose::PoseEstimator>(ps);
    for (const uwar::pose::Board &b : st.estimator->settings().boards)
      st.board_names.push_back(b.name.empty() ? 0 : g_quark_from_string(b.name.c_str()));
  } catch (const uwar::Error &e) {  /* malformed file or impossible settings */
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (NULL));
    return FALSE;
  } catch (const cv::Exception &e) {  /* OpenCV refused them */
    GST_ELEMENT_ERROR(self, LIBRARY, SETTINGS, ("%s", e.what()), (NULL));
    return FALSE;
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (NULL));
    return FALSE;
  }
  return TRUE;
}

static gboolean uw_pose_stop(GstBaseTransform *trans) {
  UwPose *self = UW_POSE(trans);
  uw::reset(self->p->state);
  return TRUE;
}

static gboolean uw_pose_set_caps(GstBaseTransform *trans, GstCaps *incaps, GstCaps *outcaps) {
  State &st = UW_POSE(trans)->p->state;
  st.have_info = gst_video_info_from_caps(&st.info, incaps);
  return TRUE;
}

static gboolean uw_pose_sink_event(GstBaseTransform *trans, GstEvent *event) {
  UwPose *self = UW_POSE(trans);
  if (GST_EVENT_TYPE(event) == GST_EVENT_FLUSH_STOP || GST_EVENT_TYPE(event) == GST_EVENT_STREAM_START) {
    if (self->p->state.estimator) self->p->state.estimator->reset();
    self->p->state.frame = 0;
  }
  return GST_BASE_TRANSFORM_CLASS(uw_pose_parent_class)->sink_event(trans, event);
}

/* A calibration made for another image size is scaled to the frame; far from it (another
 * aspect ratio, or more than 4x either way) the result is likely wrong: said once per size. */
static void warn_if_scaled_far(UwPose *self, const uwar::pose::Calibration &c, int w, int h) {
  if (c.width <= 0 || c.height <= 0 || (c.width == w && c.height == h)) return;
  const double sx = (double) w / c.width, sy = (double) h / c.height;
  const double aspect = sx / sy, scale = std::max(sx, sy) >= 1 ? std::max(sx, sy) : 1 / std::min(sx, sy);
  if (std::abs(aspect - 1) <= 0.02 && scale <= 4) return;
  GST_ELEMENT_WARNING(self, STREAM, FORMAT,
      ("the calibration is for %dx%d images but the frames are %dx%d: it is scaled by %.3g x %.3g, and "
       "poses may be wrong", c.width, c.height, w, h, sx, sy),
      ("a calibration far from the frame size (another aspect ratio, or scaled more than 4x) is "
       "probably not this camera's"));
}

/* The camera for a frame of w x h, or FALSE when none is known for it. */
static gboolean camera_for(UwPose *self, GstBuffer *buf, int w, int h, uwar::pose::Calibration *out) {
  State &st = self->p->state;
  const CameraSource &src = st.source;
  if (src.from_truth) {
    UwMarkerMeta *truth = uw_buffer_get_truth_meta(buf);
    if (truth && truth->has_camera) {
      uwar::pose::Calibration c;
      for (int i = 0; i < 9; ++i) c.camera_matrix(i / 3, i % 3) = truth->camera_matrix[i];
      for (int i = 0; i < 5; ++i) c.distortion[i] = truth->distortion[i];
      c.width = truth->width;
      c.height = truth->height;
      *out = c.scaled_to(w, h);
      return TRUE;
    }
    if (!src.have_file && !src.have_values && !(src.fov > 0)) {
      if (!st.warned_no_truth_camera) {
        GST_ELEMENT_WARNING(self, STREAM, FAILED, ("calibration=from-truth but the buffer has no truth "
            "metadata with a camera; no pose until it has"), (NULL));
        st.warned_no_truth_camera = true;
      }
      return FALSE;
    }
  }
  if (w != st.cached_w || h != st.cached_h) {
    if (src.have_file) {
      st.cached = src.file.scaled_to(w, h);
      warn_if_scaled_far(self, src.file, w, h);
    } else if (src.have_values) {
      st.cached = uwar::pose::Calibration();
      st.cached.camera_matrix = cv::Matx33d(src.fx, 0, src.cx >= 0 ? src.cx : 0.5 * (w - 1), 0, src.fy,
                                            src.cy >= 0 ? src.cy : 0.5 * (h - 1), 0, 0, 1);
      st.cached.distortion = src.distortion;
    } else {
      st.cached = uwar::pose::calibration_from_fov(src.fov, w, h);
      st.cached.distortion = src.distortion;
    }
    st.cached_w = w;
    st.cached_h = h;
  }
  *out = st.cached;
  return TRUE;
}

static GstFlowReturn uw_pose_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  UwPose *self = UW_POSE(trans);
  State &st = self->p->state;
  const guint64 t0 = uw_now_us();
  self->p->settings.copy(self, st.s);  /* no allocation: the strings keep their size while running */
  const bool post_messages = st.s.post_messages;

  UwMarkerMeta *meta = uw_buffer_get_marker_meta(buf, NULL);
  const guint64 frame_index = st.frame++;
  if (!meta && !st.warned_no_meta) {
    /* Nothing to pose, and the user would see nothing at all: say why, once. */
    GST_ELEMENT_WARNING(self, STREAM, FORMAT,
        ("the buffers carry no marker metadata, so there is nothing to pose"),
        ("no detector (arucodetect, uwaruco, aruco3detect, apriltagdetect) upstream, or an element "
         "between the detector and %s dropped the metadata (e.g. videocrop, which keeps no custom meta; "
         "crop before the detector); frame %" G_GUINT64_FORMAT, GST_OBJECT_NAME(self), frame_index));
    st.warned_no_meta = true;
  }
  uwar::pose::Calibration camera;
  if (meta && meta->width > 0 && meta->height > 0 &&
      camera_for(self, buf, meta->width, meta->height, &camera)) {
    const guint n = uw_marker_meta_n_markers(meta);
    st.inputs.resize(n);
    for (guint i = 0; i < n; ++i) {
      const UwMarker *m = uw_marker_meta_get_marker(meta, i);
      uwar::pose::PoseInput &in = st.inputs[i];
      in.id = m->id;
      in.family = uw_marker_family(m) ? uw_marker_family(m) : "";
      for (int k = 0; k < 4; ++k) in.corners[k] = cv::Point2f(m->corners[2 * k], m->corners[2 * k + 1]);
    }
    try {
      /* The filter's clock: the buffer's running time (frame count / 30 fps without PTS). */
      const GstClockTime rt = GST_BUFFER_PTS_IS_VALID(buf)
          ? gst_segment_to_running_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf)) : GST_CLOCK_TIME_NONE;
      st.estimator->estimate(st.inputs, camera, st.poses, st.boards,
                             GST_CLOCK_TIME_IS_VALID(rt) ? (double) rt / GST_SECOND : -1.0);
    } catch (const std::exception &e) {
      GST_ELEMENT_ERROR(self, STREAM, FAILED, ("pose estimation failed: %s", e.what()), (NULL));
      return GST_FLOW_ERROR;
    }
    for (guint i = 0; i < n; ++i) {
      UwMarker *m = uw_marker_meta_get_marker(meta, i);
      const uwar::pose::MarkerPose &p = st.poses[i];
      m->has_pose = p.ok;
      m->board_id = p.board;
      if (!p.ok) continue;
      for (int k = 0; k < 3; ++k) {
        m->rvec[k] = p.rvec[k];
        m->tvec[k] = p.tvec[k];
      }
      m->reprojection_error = p.rms;
    }
    for (const uwar::pose::BoardPose &b : st.boards) {
      UwBoardPose bp;
      bp.id = b.board;
      for (int k = 0; k < 3; ++k) {
        bp.rvec[k] = b.rvec[k];
        bp.tvec[k] = b.tvec[k];
      }
      bp.n_markers = b.n_markers;
      bp.reprojection_error = b.rms;
      bp.name = b.board >= 0 && (size_t) b.board < st.board_names.size() ? st.board_names[b.board] : 0;
      g_array_append_val(meta->boards, bp);
    }
    /* The camera the poses are in: uwoverlay projects with it. */
    meta->has_camera = TRUE;
    for (int i = 0; i < 9; ++i) meta->camera_matrix[i] = camera.camera_matrix(i / 3, i % 3);
    for (int i = 0; i < 5; ++i) meta->distortion[i] = camera.distortion[i];
  }
  uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);

  if (post_messages) {
    GstStructure *s = uw_marker_meta_to_structure(meta, buf, &trans->segment);
    if (!meta) {  /* one message per frame all the same: no markers, the frame's index and size */
      gst_structure_set(s, "frame", G_TYPE_UINT64, frame_index, "detector", G_TYPE_STRING, "", NULL);
      if (st.have_info)
        gst_structure_set(s, "width", G_TYPE_INT, GST_VIDEO_INFO_WIDTH(&st.info), "height", G_TYPE_INT,
                          GST_VIDEO_INFO_HEIGHT(&st.info), NULL);
    }
    if (!gst_structure_has_field(s, "boards")) {  /* always present in uwpose's message */
      GValue empty = G_VALUE_INIT;
      g_value_init(&empty, GST_TYPE_LIST);
      gst_structure_take_value(s, "boards", &empty);
    }
    gst_element_post_message(GST_ELEMENT(self), gst_message_new_element(GST_OBJECT(self), s));
  }
  return GST_FLOW_OK;
}

static void uw_pose_class_init(UwPoseClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  gobject_class->finalize = uw_pose_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_POSE(o)->p->settings; });
  trans_class->start = uw_pose_start;
  trans_class->stop = uw_pose_stop;
  trans_class->sink_event = uw_pose_sink_event;
  trans_class->set_caps = uw_pose_set_caps;
  trans_class->transform_ip = uw_pose_transform_ip;

  /* Read at start (the estimator is built then), except post-messages. */
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);
  gst_element_class_set_static_metadata(element_class, "Marker pose estimator", "Filter/Analyzer/Video",
      "Estimates the camera pose of detected markers and boards from the uwar marker metadata",
      "uwar developers");
  GST_DEBUG_CATEGORY_INIT(uw_pose_debug, "uwpose", 0, "uwar pose estimation");
}

GST_ELEMENT_REGISTER_DEFINE(uwpose, "uwpose", GST_RANK_NONE, UW_TYPE_POSE);
