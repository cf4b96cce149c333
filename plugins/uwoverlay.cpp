/* uwoverlay: draws what the markers and poses mean onto the frame, in place: marker
 * outlines with id and family, pose axes of markers and boards, and a virtual 3D model
 * (a Wavefront OBJ file or the built-in villa) at a board's or a marker's pose, filled and
 * shaded, painted far to near. Optional: the truth corners and a status line. The camera
 * comes from the marker meta (uwpose records it), so no calibration is needed here.
 * Draws on packed RGB directly and on the Y and chroma planes of I420/YV12/NV12/NV21/
 * Y42B/Y444 and on GRAY8's luma (no conversion, no copy). Text grows with the frame
 * height (its 720p size up to 720 lines, proportionally above). Algorithms: uwar::render::Canvas, uwar::render::SceneDrawer (lib/core/uwar/pose). */
#include <cmath>
#include <sstream>
#include <string>

#include <gst/video/gstvideofilter.h>
#include <gst/video/video.h>

#include "plugin.h"
#include "uwar/error.hpp"
#include "uwar/render/canvas.hpp"
#include "uwar/render/model.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"

GST_DEBUG_CATEGORY_STATIC(uw_overlay_debug);
#define GST_CAT_DEFAULT uw_overlay_debug

#define UW_TYPE_OVERLAY (uw_overlay_get_type())
G_DECLARE_FINAL_TYPE(UwOverlay, uw_overlay, UW, OVERLAY, GstVideoFilter)

/* Every format the detectors take (UW_LUMA_FORMATS, UW_PACKED_RGB_FORMATS), and ARGB/ABGR. */
#define OVERLAY_FORMATS "{ " UW_LUMA_FORMATS ", " UW_PACKED_RGB_FORMATS ", ARGB, ABGR }"

namespace {

enum {
  PROP_0, PROP_MODEL_LOCATION, PROP_MODEL_SCALE, PROP_MODEL_OFFSET, PROP_MODEL_ROTATION, PROP_MODEL_TARGET,
  PROP_SHOW_OUTLINES, PROP_SHOW_AXES, PROP_SHOW_MODEL, PROP_SHOW_TRUTH, PROP_SHOW_STATUS, PROP_AXIS_LENGTH,
  PROP_LINE_WIDTH, PROP_MODEL_TARGET_ID,
};

struct Settings {
  std::string model_location;
  double model_scale = 1.0;
  std::vector<double> model_offset{0, 0, 0};
  std::vector<double> model_rotation{0, 0, 0};
  int model_target = 0;     /* Target::Kind */
  int model_target_id = 0;  /* board index or marker id for board / marker */
  bool show_outlines = true, show_axes = true, show_model = true, show_truth = false, show_status = false;
  double axis_length = 0;
  int line_width = 2;
};

struct Target {
  enum Kind { AUTO, BOARDS, MARKERS, BOARD, MARKER, NONE } kind = AUTO;
  int id = -1;
};

struct State {
  Settings settings;  /* copy taken at start, show-* refreshed per frame */
  Target target;
  uwar::render::SceneDrawer drawer;
  uwar::render::Canvas canvas;
  std::vector<cv::Point2f> quad;
  std::string text;
};

const cv::Scalar kOutline(0, 230, 0), kCorner0(0, 0, 255), kTruth(255, 0, 255), kText(255, 255, 255);

cv::Vec3d triple(const char *prop, const std::vector<double> &v) {
  if (v.size() != 3 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
    throw uwar::Error(std::string(prop) + " must be three finite numbers <x, y, z> (has " +
                      std::to_string(v.size()) + " values)");
  return cv::Vec3d(v[0], v[1], v[2]);
}

/* model-target's choices, in Target::Kind's order. */
const GEnumValue kTargets[] = {
    {Target::AUTO, "Every board with a pose, else every marker with one", "auto"},
    {Target::BOARDS, "Every board with a pose", "boards"},
    {Target::MARKERS, "Every marker with a pose", "markers"},
    {Target::BOARD, "The board of index model-target-id", "board"},
    {Target::MARKER, "The marker of id model-target-id", "marker"},
    {Target::NONE, "No model", "none"},
    {0, NULL, NULL}};

GType uw_overlay_target_get_type() {
  static GType type = 0;
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static("UwOverlayModelTarget", kTargets));
  return type;
}

}  // namespace

struct _UwOverlay {
  GstVideoFilter parent;
  Settings *settings;
  State *state;
};

G_DEFINE_TYPE(UwOverlay, uw_overlay, GST_TYPE_VIDEO_FILTER);

static void uw_overlay_init(UwOverlay *self) {
  self->settings = new Settings();
  self->state = new State();
}

static void uw_overlay_finalize(GObject *object) {
  UwOverlay *self = UW_OVERLAY(object);
  delete self->settings;
  delete self->state;
  G_OBJECT_CLASS(uw_overlay_parent_class)->finalize(object);
}

static void uw_overlay_set_property(GObject *object, guint prop_id, const GValue *value, GParamSpec *pspec) {
  UwOverlay *self = UW_OVERLAY(object);
  Settings &s = *self->settings;
  auto str = [&]() { const gchar *v = g_value_get_string(value); return std::string(v ? v : ""); };
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_MODEL_LOCATION: s.model_location = str(); break;
    case PROP_MODEL_SCALE: s.model_scale = g_value_get_double(value); break;
    case PROP_MODEL_OFFSET: s.model_offset = uw_value_array_doubles(value); break;
    case PROP_MODEL_ROTATION: s.model_rotation = uw_value_array_doubles(value); break;
    case PROP_MODEL_TARGET: s.model_target = g_value_get_enum(value); break;
    case PROP_MODEL_TARGET_ID: s.model_target_id = g_value_get_int(value); break;
    case PROP_SHOW_OUTLINES: s.show_outlines = g_value_get_boolean(value); break;
    case PROP_SHOW_AXES: s.show_axes = g_value_get_boolean(value); break;
    case PROP_SHOW_MODEL: s.show_model = g_value_get_boolean(value); break;
    case PROP_SHOW_TRUTH: s.show_truth = g_value_get_boolean(value); break;
    case PROP_SHOW_STATUS: s.show_status = g_value_get_boolean(value); break;
    case PROP_AXIS_LENGTH: s.axis_length = g_value_get_double(value); break;
    case PROP_LINE_WIDTH: s.line_width = g_value_get_int(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_overlay_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwOverlay *self = UW_OVERLAY(object);
  const Settings &s = *self->settings;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_MODEL_LOCATION: g_value_set_string(value, s.model_location.c_str()); break;
    case PROP_MODEL_SCALE: g_value_set_double(value, s.model_scale); break;
    case PROP_MODEL_OFFSET: uw_value_array_set_doubles(value, s.model_offset); break;
    case PROP_MODEL_ROTATION: uw_value_array_set_doubles(value, s.model_rotation); break;
    case PROP_MODEL_TARGET: g_value_set_enum(value, s.model_target); break;
    case PROP_MODEL_TARGET_ID: g_value_set_int(value, s.model_target_id); break;
    case PROP_SHOW_OUTLINES: g_value_set_boolean(value, s.show_outlines); break;
    case PROP_SHOW_AXES: g_value_set_boolean(value, s.show_axes); break;
    case PROP_SHOW_MODEL: g_value_set_boolean(value, s.show_model); break;
    case PROP_SHOW_TRUTH: g_value_set_boolean(value, s.show_truth); break;
    case PROP_SHOW_STATUS: g_value_set_boolean(value, s.show_status); break;
    case PROP_AXIS_LENGTH: g_value_set_double(value, s.axis_length); break;
    case PROP_LINE_WIDTH: g_value_set_int(value, s.line_width); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_overlay_start(GstBaseTransform *trans) {
  UwOverlay *self = UW_OVERLAY(trans);
  GST_OBJECT_LOCK(self);
  const Settings s = *self->settings;
  GST_OBJECT_UNLOCK(self);
  State &st = *self->state;
  if (!s.model_location.empty() && !uw_check_input_file(GST_ELEMENT(self), "model-location", s.model_location))
    return FALSE;
  try {
    st.settings = s;
    st.target.kind = (Target::Kind) s.model_target;
    st.target.id = s.model_target_id;
    const cv::Vec3d offset = triple("model-offset", s.model_offset);
    const cv::Vec3d rotation = triple("model-rotation", s.model_rotation);
    uwar::render::Model model = s.model_location.empty() ? uwar::render::default_villa() : uwar::render::load_obj(s.model_location);
    st.drawer.set_model(std::move(model), s.model_scale, offset, rotation);
  } catch (const std::exception &e) {  /* uwar::Error: malformed model or impossible settings */
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (NULL));
    return FALSE;
  }
  return TRUE;
}

/* Points the canvas at the frame's planes (views, stride honoured). */
static gboolean setup_canvas(uwar::render::Canvas &canvas, GstVideoFrame *frame) {
  const GstVideoFormat fmt = GST_VIDEO_FRAME_FORMAT(frame);
  const int w = GST_VIDEO_FRAME_WIDTH(frame), h = GST_VIDEO_FRAME_HEIGHT(frame);
  auto comp_view = [&](int comp, int channels) {
    return uwar::imgproc::plane_view(static_cast<uint8_t *>(GST_VIDEO_FRAME_COMP_DATA(frame, comp)),
                            GST_VIDEO_FRAME_COMP_WIDTH(frame, comp), GST_VIDEO_FRAME_COMP_HEIGHT(frame, comp),
                            GST_VIDEO_FRAME_COMP_STRIDE(frame, comp), channels);
  };
  const cv::Mat y = uwar::imgproc::plane_view(static_cast<uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(frame, 0)), w, h,
                                     GST_VIDEO_FRAME_PLANE_STRIDE(frame, 0));
  switch (fmt) {
    case GST_VIDEO_FORMAT_I420: case GST_VIDEO_FORMAT_YV12: case GST_VIDEO_FORMAT_Y42B: case GST_VIDEO_FORMAT_Y444:
      canvas.set_planar(y, comp_view(GST_VIDEO_COMP_U, 1), comp_view(GST_VIDEO_COMP_V, 1));
      return TRUE;
    case GST_VIDEO_FORMAT_GRAY8:
      canvas.set_gray(y);
      return TRUE;
    case GST_VIDEO_FORMAT_NV12: case GST_VIDEO_FORMAT_NV21: {
      const cv::Mat uv = uwar::imgproc::plane_view(static_cast<uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(frame, 1)),
                                          GST_VIDEO_FRAME_COMP_WIDTH(frame, 1), GST_VIDEO_FRAME_COMP_HEIGHT(frame, 1),
                                          GST_VIDEO_FRAME_PLANE_STRIDE(frame, 1), 2);
      canvas.set_nv(y, uv, fmt == GST_VIDEO_FORMAT_NV21);
      return TRUE;
    }
    default: {
      uwar::imgproc::PackedLayout layout;
      if (!uw_packed_layout(&frame->info, &layout)) return FALSE;
      canvas.set_packed(uw_plane_view(frame, 0), layout);
      return TRUE;
    }
  }
}

static uwar::pose::Calibration camera_of(const UwMarkerMeta *meta) {
  uwar::pose::Calibration c;
  for (int i = 0; i < 9; ++i) c.camera_matrix(i / 3, i % 3) = meta->camera_matrix[i];
  for (int i = 0; i < 5; ++i) c.distortion[i] = meta->distortion[i];
  return c;
}

/* Axis length for a marker when axis-length is 0: half its side, from its pixel size and depth. */
static double auto_axis_length(const UwMarker *m, const uwar::pose::Calibration &camera) {
  double side = 0;
  for (int k = 0; k < 4; ++k) {
    const int j = (k + 1) % 4;
    side += std::hypot(m->corners[2 * j] - m->corners[2 * k], m->corners[2 * j + 1] - m->corners[2 * k + 1]) / 4;
  }
  return 0.5 * side * m->tvec[2] / camera.fx();
}

/* Text and marks grow with the frame: their 720p size up to 720 lines, proportionally above
 * (readable on 1440p and 4K output). */
static double text_factor(int height) { return std::max(1.0, height / 720.0); }

static GstFlowReturn uw_overlay_transform_frame_ip(GstVideoFilter *filter, GstVideoFrame *frame) {
  UwOverlay *self = UW_OVERLAY(filter);
  State &st = *self->state;
  const guint64 t0 = uw_now_us();
  GST_OBJECT_LOCK(self);
  const Settings &cur = *self->settings;
  const bool show_outlines = cur.show_outlines, show_axes = cur.show_axes, show_model = cur.show_model,
             show_truth = cur.show_truth, show_status = cur.show_status;
  const double axis_length = cur.axis_length;
  const int lw = cur.line_width;
  GST_OBJECT_UNLOCK(self);

  GstBuffer *buf = frame->buffer;
  UwMarkerMeta *meta = uw_buffer_get_marker_meta(buf, NULL);
  UwMarkerMeta *truth = show_truth ? uw_buffer_get_truth_meta(buf) : NULL;
  const guint n = meta ? uw_marker_meta_n_markers(meta) : 0;
  const bool any_truth = truth && uw_marker_meta_n_markers(truth) > 0;
  if (n == 0 && !any_truth && !show_status) {  /* nothing to draw: the frame stays bit-exact */
    uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
    return GST_FLOW_OK;
  }
  uwar::render::Canvas &canvas = st.canvas;
  if (!setup_canvas(canvas, frame)) {
    GST_ELEMENT_ERROR(self, STREAM, FORMAT, ("unsupported format %s",
        gst_video_format_to_string(GST_VIDEO_FRAME_FORMAT(frame))), (NULL));
    return GST_FLOW_ERROR;
  }
  const double tf = text_factor(canvas.height());
  const int text_thickness = std::max(1, (int) std::lround(tf));
  const float tfp = (float) tf;
  /* Corners refer to meta->width x height; follow a scaled frame. */
  auto scale_of = [&](const UwMarkerMeta *m, double *sx, double *sy) {
    *sx = m->width > 0 ? (double) canvas.width() / m->width : 1.0;
    *sy = m->height > 0 ? (double) canvas.height() / m->height : 1.0;
  };
  auto quad_of = [&](const UwMarker *mk, double sx, double sy) {
    st.quad.resize(4);
    for (int k = 0; k < 4; ++k) st.quad[k] = cv::Point2f((float) (mk->corners[2 * k] * sx), (float) (mk->corners[2 * k + 1] * sy));
  };

  if (any_truth) {
    double sx, sy;
    scale_of(truth, &sx, &sy);
    for (guint i = 0; i < uw_marker_meta_n_markers(truth); ++i) {
      quad_of(uw_marker_meta_get_marker(truth, i), sx, sy);
      canvas.polyline(st.quad, true, kTruth, std::max(1, lw - 1));
    }
  }

  if (n > 0) {
    double sx, sy;
    scale_of(meta, &sx, &sy);
    const bool can_project = meta->has_camera && std::abs(sx - 1) < 1e-9 && std::abs(sy - 1) < 1e-9;
    const uwar::pose::Calibration camera = can_project ? camera_of(meta) : uwar::pose::Calibration();
    for (guint i = 0; i < n; ++i) {
      const UwMarker *mk = uw_marker_meta_get_marker(meta, i);
      if (show_outlines) {
        quad_of(mk, sx, sy);
        canvas.polyline(st.quad, true, kOutline, lw);
        const float c = 2 * tfp;
        canvas.fill({st.quad[0] - cv::Point2f(c, c), st.quad[0] + cv::Point2f(c, -c), st.quad[0] + cv::Point2f(c, c),
                     st.quad[0] + cv::Point2f(-c, c)}, kCorner0);
        st.text = std::to_string(mk->id) + " " + (uw_marker_family(mk) ? uw_marker_family(mk) : "");
        canvas.text(st.text, st.quad[0] + cv::Point2f(4 * tfp, -6 * tfp), 0.45 * tf, kOutline, text_thickness);
      }
      if (show_axes && can_project && mk->has_pose)
        st.drawer.draw_axes(canvas, camera, cv::Vec3d(mk->rvec), cv::Vec3d(mk->tvec),
                            axis_length > 0 ? axis_length : auto_axis_length(mk, camera), lw);
    }
    /* The model hides the markers it stands on, as the real object would. */
    if (can_project && show_model && st.target.kind != Target::NONE) {
      const bool boards = st.target.kind == Target::BOARDS || st.target.kind == Target::BOARD ||
                          (st.target.kind == Target::AUTO && meta->boards->len > 0);
      if (boards) {
        for (guint b = 0; b < meta->boards->len; ++b) {
          const UwBoardPose &bp = g_array_index(meta->boards, UwBoardPose, b);
          if (st.target.kind == Target::BOARD && bp.id != st.target.id) continue;
          st.drawer.draw_model(canvas, camera, cv::Vec3d(bp.rvec), cv::Vec3d(bp.tvec));
        }
      } else {
        for (guint i = 0; i < n; ++i) {
          const UwMarker *mk = uw_marker_meta_get_marker(meta, i);
          if (!mk->has_pose || (st.target.kind == Target::MARKER && mk->id != st.target.id)) continue;
          st.drawer.draw_model(canvas, camera, cv::Vec3d(mk->rvec), cv::Vec3d(mk->tvec));
        }
      }
    }
    if (show_axes && can_project) {
      for (guint b = 0; b < meta->boards->len; ++b) {
        const UwBoardPose &bp = g_array_index(meta->boards, UwBoardPose, b);
        double len = axis_length > 0 ? 2 * axis_length : 0;
        for (guint i = 0; len == 0 && i < n; ++i) {
          const UwMarker *mk = uw_marker_meta_get_marker(meta, i);
          if (mk->board_id == bp.id && mk->has_pose) len = 2 * auto_axis_length(mk, camera);
        }
        st.drawer.draw_axes(canvas, camera, cv::Vec3d(bp.rvec), cv::Vec3d(bp.tvec), len > 0 ? len : 0.1, lw + 1);
      }
    }
  }

  if (show_status) {
    guint64 total_us = 0;
    if (UwTimingMeta *tm = uw_buffer_get_timing_meta(buf))
      for (guint i = 0; i < tm->entries->len; ++i) total_us += g_array_index(tm->entries, UwTiming, i).time_us;
    char line[160];
    g_snprintf(line, sizeof line, "%s: %u markers, %.1f ms/frame", meta ? uw_marker_meta_detector(meta) : "no detector",
               n, total_us / 1000.0);
    canvas.text(line, cv::Point2f(8 * tfp, 20 * tfp), 0.5 * tf, cv::Scalar(0, 0, 0), 3 * text_thickness);
    canvas.text(line, cv::Point2f(8 * tfp, 20 * tfp), 0.5 * tf, kText, text_thickness);
  }
  uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
  return GST_FLOW_OK;
}

static void uw_overlay_class_init(UwOverlayClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  gobject_class->set_property = uw_overlay_set_property;
  gobject_class->get_property = uw_overlay_get_property;
  gobject_class->finalize = uw_overlay_finalize;
  GST_BASE_TRANSFORM_CLASS(klass)->start = uw_overlay_start;
  GST_VIDEO_FILTER_CLASS(klass)->transform_frame_ip = uw_overlay_transform_frame_ip;

  const GParamFlags ready = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY);
  const GParamFlags playing = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  const Settings d;
  g_object_class_install_property(gobject_class, PROP_MODEL_LOCATION,
      g_param_spec_string("model-location", "Model location",
          "Wavefront OBJ file of the virtual object (metres, +Z up out of the board); empty = the built-in "
          "villa (0.6 x 0.6 m, fits the baiae board)", "", ready));
  g_object_class_install_property(gobject_class, PROP_MODEL_SCALE,
      g_param_spec_double("model-scale", "Model scale", "Factor applied to the model's coordinates",
          1e-6, 1e6, d.model_scale, ready));
  GParamSpec *number = g_param_spec_double("value", "Value", "A coordinate", -G_MAXDOUBLE, G_MAXDOUBLE, 0,
                                           G_PARAM_READWRITE);
  g_object_class_install_property(gobject_class, PROP_MODEL_OFFSET,
      gst_param_spec_array("model-offset", "Model offset",
          "<x, y, z> metres: where the model's origin sits in the board/marker frame", number, ready));
  g_object_class_install_property(gobject_class, PROP_MODEL_ROTATION,
      gst_param_spec_array("model-rotation", "Model rotation",
          "<rx, ry, rz> degrees about X, then Y, then Z, applied before the offset (e.g. <90.0, 0.0, 0.0> "
          "for a Y-up OBJ)", g_param_spec_double("value", "Value", "An angle in degrees", -G_MAXDOUBLE,
              G_MAXDOUBLE, 0, G_PARAM_READWRITE), ready));
  g_object_class_install_property(gobject_class, PROP_MODEL_TARGET,
      g_param_spec_enum("model-target", "Model target",
          "Where the model stands: auto (every board with a pose, else every marker with one), boards, "
          "markers, board (index model-target-id), marker (id model-target-id), none",
          uw_overlay_target_get_type(), d.model_target, ready));
  g_object_class_install_property(gobject_class, PROP_MODEL_TARGET_ID,
      g_param_spec_int("model-target-id", "Model target id",
          "model-target=board: the board's index in the meta; model-target=marker: the marker's id",
          0, G_MAXINT, d.model_target_id, ready));
  g_object_class_install_property(gobject_class, PROP_SHOW_OUTLINES,
      g_param_spec_boolean("show-outlines", "Show outlines", "Draw marker outlines with id and family",
          d.show_outlines, playing));
  g_object_class_install_property(gobject_class, PROP_SHOW_AXES,
      g_param_spec_boolean("show-axes", "Show axes", "Draw the pose axes of markers and boards (X red, Y green, Z blue)",
          d.show_axes, playing));
  g_object_class_install_property(gobject_class, PROP_SHOW_MODEL,
      g_param_spec_boolean("show-model", "Show model", "Draw the 3D model", d.show_model, playing));
  g_object_class_install_property(gobject_class, PROP_SHOW_TRUTH,
      g_param_spec_boolean("show-truth", "Show truth", "Draw the truth corners (magenta) when truth metadata is present",
          d.show_truth, playing));
  g_object_class_install_property(gobject_class, PROP_SHOW_STATUS,
      g_param_spec_boolean("show-status", "Show status",
          "Draw a status line on every frame: detector, markers found, ms per frame from the timing meta",
          d.show_status, playing));
  g_object_class_install_property(gobject_class, PROP_AXIS_LENGTH,
      g_param_spec_double("axis-length", "Axis length",
          "Marker axis length in metres (board axes twice as long); 0 = half the marker's side", 0, 100,
          d.axis_length, playing));
  g_object_class_install_property(gobject_class, PROP_LINE_WIDTH,
      g_param_spec_int("line-width", "Line width", "Line width in pixels", 1, 20, d.line_width, playing));

  GstCaps *caps = gst_caps_from_string("video/x-raw, format=(string)" OVERLAY_FORMATS);
  gst_element_class_add_pad_template(element_class, gst_pad_template_new("sink", GST_PAD_SINK, GST_PAD_ALWAYS, caps));
  gst_element_class_add_pad_template(element_class, gst_pad_template_new("src", GST_PAD_SRC, GST_PAD_ALWAYS, caps));
  gst_caps_unref(caps);
  gst_element_class_set_static_metadata(element_class, "Augmented reality overlay", "Filter/Editor/Video",
      "Draws marker outlines, pose axes and a shaded 3D model at the poses in the uwar marker metadata",
      "uwar developers");
  GST_DEBUG_CATEGORY_INIT(uw_overlay_debug, "uwoverlay", 0, "uwar overlay");
}

GST_ELEMENT_REGISTER_DEFINE(uwoverlay, "uwoverlay", GST_RANK_NONE, UW_TYPE_OVERLAY);
