/* uwscenesrc: synthetic underwater marker video with exact ground truth on every buffer
 * (a UwMarkerMeta flagged UW_MARKER_META_FLAG_TRUTH) and optionally in a JSON-lines file.
 * Algorithm: uwar::scene::SceneRenderer (lib/core/uwar/scene); docs/uwscenesrc.md. */
#include <cstdio>
#include <string>

#include <gst/base/gstpushsrc.h>
#include <gst/video/video.h>
#include <opencv2/imgproc.hpp>

#include "plugin.h"
#include "uwar/io/files.hpp"
#include "uwar/marker.hpp"
#include "uwar/scene/scene.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"
#include "uwsettings.h"

GST_DEBUG_CATEGORY_STATIC(uw_scene_src_debug);
#define GST_CAT_DEFAULT uw_scene_src_debug

using uwar::scene::SceneParams;

/* The closed choices, kept by name (the nick) as lib/core/uwar/scene takes them. */
static const GEnumValue kEnvironments[] = {
    {0, "Moderate turbidity, 5-7 m, GoPro 1080p (A4 sheet, approach)", "env1"},
    {1, "High turbidity, 5-6 m, iPad 1080p (Baiae board, approach)", "env2"},
    {2, "Moderate turbidity, 20-22 m, VIRB 1920x1440 (A4 sheet, orbit)", "env3"},
    {3, "Low turbidity, 7-9 m, SHIELD tablet 1080p (A4 sheet, handheld)", "env4"},
    {4, "No preset: the properties alone", "custom"},
    {0, NULL, NULL}};
static const GEnumValue kTargets[] = {
    {0, "A4 sheet, 2x3 markers of 7 cm", "sheet"},
    {1, "The Baiae board, 3x3 markers of 19 cm", "baiae"},
    {2, "One 15 cm marker", "single"},
    {0, NULL, NULL}};
static const GEnumValue kPaths[] = {
    {0, "Far to near", "approach"},
    {1, "Around the target", "orbit"},
    {2, "Shake and drift", "handheld"},
    {3, "The trajectory-location CSV", "file"},
    {0, NULL, NULL}};
static const GEnumValue kWaterTypes[] = {
    {0, "Jerlov I (clearest ocean)", "I"}, {1, "Jerlov IA", "IA"}, {2, "Jerlov IB", "IB"},
    {3, "Jerlov II", "II"}, {4, "Jerlov III", "III"}, {5, "Jerlov coastal 1C", "1C"},
    {6, "Jerlov coastal 3C", "3C"}, {7, "Jerlov coastal 5C", "5C"}, {8, "Jerlov coastal 7C", "7C"},
    {9, "Jerlov coastal 9C (most turbid)", "9C"}, {0, NULL, NULL}};

#define UW_DEFINE_ENUM(fn, name, values)                                                   \
  static GType fn() {                                                                      \
    static GType type = 0;                                                                 \
    if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static(name, values)); \
    return type;                                                                           \
  }
UW_DEFINE_ENUM(environment_get_type, "UwSceneEnvironment", kEnvironments)
UW_DEFINE_ENUM(target_get_type, "UwSceneTarget", kTargets)
UW_DEFINE_ENUM(path_get_type, "UwScenePath", kPaths)
UW_DEFINE_ENUM(water_type_get_type, "UwSceneWaterType", kWaterTypes)

/* The properties as the user set them (under the object lock). The environment and the
 * target are presets: uwsettings resolves them (environment, then target, then every
 * property set explicitly, in whatever order they were set), for get_property and copy(). */
struct SceneSettings {
  std::string environment = "env1";
  SceneParams params;  /* its defaults are the properties' documented fallbacks */
  std::string truth_location;
  bool is_live = false;
};

/* The presets: the recording site (all of SceneParams it stands for, the target included),
 * then the target (the grid and sheet). */
static void apply_environment(SceneSettings &s) { uwar::scene::apply_environment(s.environment, s.params); }
static void apply_target(SceneSettings &s) { uwar::scene::apply_target_preset(s.params); }

enum : unsigned { kLiveGroup = 1u };  /* is-live: the base class is told at once */

/* Changes take effect at the next start (READY -> PAUSED). Nicks are the names. */
static const uw::Table<SceneSettings> &table() {
  using S = SceneSettings;
  using P = SceneParams;
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  static const auto &t = *new uw::Table<S>{
      uw::preset<apply_environment>(uw::enumeration("environment", "environment",
          "Recording site preset after the chapter's Table 2: env1, env2, env3, env4, or custom "
          "(water, depth, camera, frame size and rate, target and path; other properties override it)",
          &S::environment, environment_get_type, rw)),
      uw::preset<apply_target>(uw::enumeration("target", "target",
          "Marker target preset: sheet (A4, 2x3 markers of 7 cm), baiae (3x3 of 19 cm), "
          "single (one 15 cm marker); default: the environment's", &S::params, &P::target, target_get_type, rw)),
      uw::string("dictionary", "dictionary", "ArUco dictionary name (DICT_6X6_50, ...) or AprilTag family "
          "(tag36h11, tag25h9, tag16h5)", &S::params, &P::dictionary, rw),
      uw::number("marker-size", "marker-size", "Marker side including its black border (m)", &S::params,
          &P::marker_size, 0.005, 5, rw),
      uw::number("columns", "columns", "Markers per row of the grid", &S::params, &P::columns, 1, 20, rw),
      uw::number("rows", "rows", "Rows of markers", &S::params, &P::rows, 1, 20, rw),
      uw::number("gap", "gap", "Distance between neighbouring markers (m)", &S::params, &P::gap, 0, 5, rw),
      uw::number("first-id", "first-id", "Id of the top-left marker; ids run row by row", &S::params,
          &P::first_id, 0, 100000, rw),
      uw::enumeration("path", "path", "Camera path: approach (far to near), orbit, handheld (shake and drift), "
          "or file (trajectory-location); default: the environment's", &S::params, &P::path, path_get_type, rw),
      uw::number("path-duration", "path-duration", "Seconds the path takes (default: the environment's video "
          "length)", &S::params, &P::path_seconds, 0.1, 100000, rw),
      uw::number("frame-step", "frame-step", "Frame n shows the scene at n x frame-step frame periods "
          "(1: every frame; N: every N-th frame of the path, each exposed for one frame period)",
          &S::params, &P::frame_step, 1, 100000, rw),
      uw::string("trajectory-location", "trajectory-location", "CSV trajectory for path=file: lines "
          "'t, x, y, z, rx, ry, rz' (seconds; camera centre in the target frame, m; camera-to-target "
          "Rodrigues rotation)", &S::params, &P::trajectory_location, rw),
      uw::number("fov", "fov", "Horizontal field of view in degrees (unless focal-length is set)", &S::params,
          &P::hfov_deg, 5, 170, rw),
      uw::number("focal-length", "focal-length", "Focal length in pixels (0: from fov)", &S::params, &P::focal_px,
          0, 100000, rw),
      uw::number("k1", "k1", "Radial distortion k1 (OpenCV model)", &S::params, &P::k1, -1, 1, rw),
      uw::number("k2", "k2", "Radial distortion k2 (OpenCV model)", &S::params, &P::k2, -1, 1, rw),
      uw::enumeration("water-type", "water-type", "Jerlov water type: I, IA, IB, II, III, 1C, 3C, 5C, 7C, 9C; "
          "default: the environment's", &S::params, &P::water_type, water_type_get_type, rw),
      uw::number("turbidity", "turbidity", "Scale of the water's attenuation and scattering (0: clear)",
          &S::params, &P::turbidity, 0, 10, rw),
      uw::number("depth", "depth", "Depth below the surface (m): sunlight loses red first", &S::params,
          &P::depth, 0, 200, rw),
      uw::number("noise", "noise", "Sensor noise scale (shot + read noise, 0: none)", &S::params, &P::noise,
          0, 10, rw),
      uw::number("particles", "particles", "Marine snow density scale (0: none)", &S::params, &P::particles,
          0, 20, rw),
      uw::number("caustics", "caustics", "Strength of sunlight caustics on the target (0: none)", &S::params,
          &P::caustics, 0, 1, rw),
      uw::number("seed", "seed", "Seed of noise, particles and shake: the same seed renders identical frames",
          &S::params, &P::seed, 0, G_MAXUINT64, rw),
      uw::string("backdrop-location", "backdrop-location", "Photo behind the target (resized to the frame); "
          "empty: a procedural sea floor", &S::params, &P::backdrop_location, rw),
      uw::string("truth-location", "truth-location", "JSON-lines file receiving the truth of every frame "
          "(empty: none)", &S::truth_location, rw),
      uw::in_group(kLiveGroup, uw::boolean("is-live", "is-live",
          "Behave as a live source (frames at the clock's pace)", &S::is_live, rw)),
      uw::number("floor-depth", "floor-depth", "Seabed this far below the sheet's centre (m); the baiae board "
          "lies on its mosaic floor", &S::params, &P::floor_depth, 0, 100, rw),
      uw::boolean("hand", "hand", "A diver's gloved hand holds the sheet's left edge, the thumb now and then "
          "over the first marker column", &S::params, &P::hand, rw),
      uw::number("fish", "fish", "Fish passing in front of the target (0 = none; 4 per unit)", &S::params,
          &P::fish, 0, 20, rw),
      uw::number("torch", "torch", "Torch cone from the camera (0 = none; 1: its light at 1 m equals the "
          "brightest sunlight)", &S::params, &P::torch, 0, 10, rw),
      uw::number("torch-angle", "torch-angle", "Half-width of the torch's cone in degrees, where its light "
          "is half (a spot ~15, a video light 50-60)", &S::params, &P::torch_angle, 5, 80, rw),
      uw::number("vignetting", "vignetting", "Lens vignetting (0 = none, 1: corners at 40 %)", &S::params,
          &P::vignetting, 0, 1, rw),
      uw::number("motion-blur", "motion-blur", "Exposure time in frame periods over which the camera's motion "
          "smears the image (0 = none)", &S::params, &P::motion_blur, 0, 1, rw),
      uw::number("grain", "grain", "Spatial correlation of the camera's noise after its processing and "
          "compression (0 = independent pixels, 1 = blotches of ~3 px)", &S::params, &P::grain, 0, 1, rw),
      uw::number("white-balance", "white-balance", "The camera's own white balance on its linear signal before "
          "the 8-bit video: gains (veil_max / veil_c)^this toward the water's veiling light, each <= 4 "
          "(0 = none: the water's cast as the sensor sees it, 1 = the open water made grey)", &S::params,
          &P::white_balance, 0, 1, rw),
  };
  return t;
}

/* Streaming state: only the streaming thread touches it between start and stop. */
struct SceneState {
  uwar::scene::SceneRenderer *renderer = nullptr;
  SceneParams params;          /* resolved at start */
  GstVideoInfo info;
  cv::Mat bgr, yuv;            /* scratch, reused every frame */
  uwar::scene::FrameTruth truth;
  uwar::io::OutputFile truth_file;  /* every write and the close checked (uwar/io/files.hpp) */
  guint64 frame = 0;
  guint64 rendered = 0, skipped = 0;  /* live: frames pushed, and lost (behind the clock) */
  GstClockTime origin = GST_CLOCK_TIME_NONE;  /* live: running time of frame 0's exposure */
  GstClockID wait_id = nullptr;  /* live: the wait in progress (object lock) */
  gboolean flushing = FALSE;     /* object lock */
};

struct Private {
  uw::Settings<SceneSettings> settings;
  SceneState state;
};

struct _UwSceneSrc {
  GstPushSrc parent;
  Private *p;
};

#define UW_TYPE_SCENE_SRC (uw_scene_src_get_type())
G_DECLARE_FINAL_TYPE(UwSceneSrc, uw_scene_src, UW, SCENE_SRC, GstPushSrc)
G_DEFINE_TYPE(UwSceneSrc, uw_scene_src, GST_TYPE_PUSH_SRC);

static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS,
    GST_STATIC_CAPS(GST_VIDEO_CAPS_MAKE("{ RGB, BGR, BGRx, I420, NV12 }")));

static void uw_scene_src_init(UwSceneSrc *self) {
  self->p = new Private();
  gst_base_src_set_format(GST_BASE_SRC(self), GST_FORMAT_TIME);
  gst_base_src_set_live(GST_BASE_SRC(self), FALSE);
}

static void uw_scene_src_finalize(GObject *object) {
  UwSceneSrc *self = UW_SCENE_SRC(object);
  delete self->p->state.renderer;
  delete self->p;
  G_OBJECT_CLASS(uw_scene_src_parent_class)->finalize(object);
}

/* After a set: is-live goes to the base class at once. */
static void uw_scene_src_on_set(GObject *object, unsigned group) {
  if (!(group & kLiveGroup)) return;
  UwSceneSrc *self = UW_SCENE_SRC(object);
  GST_OBJECT_LOCK(self);
  const gboolean live = self->p->settings.value.is_live;
  GST_OBJECT_UNLOCK(self);
  gst_base_src_set_live(GST_BASE_SRC(self), live);
}

/* Validates every setting (names, files, ranges) before anything flows: a bad value
 * fails the state change with an error naming it. */
static gboolean uw_scene_src_start(GstBaseSrc *base) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  SceneState &st = self->p->state;
  SceneSettings s;
  try {
    self->p->settings.copy(self, s);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (nullptr));
    return FALSE;
  }
  st.params = s.params;
  const std::string &truth_location = s.truth_location;
  if (st.params.path == uwar::scene::Path::File && !st.params.trajectory_location.empty() &&
      !uw_check_input_file(GST_ELEMENT(self), "trajectory-location", st.params.trajectory_location))
    return FALSE;
  if (!st.params.backdrop_location.empty() &&
      !uw_check_input_file(GST_ELEMENT(self), "backdrop-location", st.params.backdrop_location))
    return FALSE;
  try {
    /* A small renderer checks the dictionary, ids, backdrop and trajectory now. */
    SceneParams probe = st.params;
    probe.width = 32;
    probe.height = 32;
    uwar::scene::SceneRenderer check(probe);
  } catch (const std::exception &e) {  /* uwar::Error, and cv::Exception or bad_alloc: never past start */
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (nullptr));
    return FALSE;
  }
  if (!truth_location.empty()) {
    try {
      st.truth_file.open(truth_location, "truth-location");
    } catch (const std::exception &e) {
      GST_ELEMENT_ERROR(self, RESOURCE, OPEN_WRITE, ("%s", e.what()), (nullptr));
      return FALSE;
    }
  }
  st.frame = st.rendered = st.skipped = 0;
  st.origin = GST_CLOCK_TIME_NONE;
  return TRUE;
}

static gboolean uw_scene_src_stop(GstBaseSrc *base) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  SceneState &st = self->p->state;
  delete st.renderer;
  st.renderer = nullptr;
  if (st.truth_file.is_open()) {
    try {
      st.truth_file.close();
    } catch (const std::exception &e) {
      GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("%s", e.what()), (nullptr));
      return FALSE;
    }
  }
  return TRUE;
}

/* Unfixed width, height and rate become the environment's. */
static GstCaps *uw_scene_src_fixate(GstBaseSrc *base, GstCaps *caps) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  SceneSettings settings;
  try {
    self->p->settings.copy(self, settings);
  } catch (const std::exception &) {
    /* start() has reported it already. */
  }
  const SceneParams &p = settings.params;
  caps = gst_caps_make_writable(caps);
  caps = gst_caps_truncate(caps);
  GstStructure *s = gst_caps_get_structure(caps, 0);
  gst_structure_fixate_field_nearest_int(s, "width", p.width);
  gst_structure_fixate_field_nearest_int(s, "height", p.height);
  int fps_n, fps_d;
  gst_util_double_to_fraction(p.fps, &fps_n, &fps_d);
  if (std::abs(p.fps - 30000.0 / 1001.0) < 1e-6) fps_n = 30000, fps_d = 1001;
  gst_structure_fixate_field_nearest_fraction(s, "framerate", fps_n, fps_d);
  if (gst_structure_has_field(s, "pixel-aspect-ratio"))
    gst_structure_fixate_field_nearest_fraction(s, "pixel-aspect-ratio", 1, 1);
  return GST_BASE_SRC_CLASS(uw_scene_src_parent_class)->fixate(base, caps);
}

static gboolean uw_scene_src_set_caps(GstBaseSrc *base, GstCaps *caps) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  SceneState &st = self->p->state;
  GstVideoInfo info;
  if (!gst_video_info_from_caps(&info, caps)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, ("invalid caps %" GST_PTR_FORMAT, caps), (nullptr));
    return FALSE;
  }
  if (info.fps_n <= 0 || info.fps_d <= 0) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION,
                      ("uwscenesrc needs a positive framerate, got %d/%d", info.fps_n, info.fps_d), (nullptr));
    return FALSE;
  }
  const GstVideoFormat fmt = GST_VIDEO_INFO_FORMAT(&info);
  if ((fmt == GST_VIDEO_FORMAT_I420 || fmt == GST_VIDEO_FORMAT_NV12) &&
      (info.width % 2 || info.height % 2)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION,
                      ("%s needs an even frame size, got %dx%d", gst_video_format_to_string(fmt),
                       info.width, info.height), (nullptr));
    return FALSE;
  }
  SceneParams p = st.params;
  p.width = info.width;
  p.height = info.height;
  p.fps = (double) info.fps_n / info.fps_d;
  try {
    delete st.renderer;
    st.renderer = nullptr;
    st.renderer = new uwar::scene::SceneRenderer(p);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()), (nullptr));
    return FALSE;
  }
  st.info = info;
  /* Push sources allocate blocksize bytes per buffer: one frame. */
  gst_base_src_set_blocksize(base, (guint) GST_VIDEO_INFO_SIZE(&info));
  return TRUE;
}

static gboolean uw_scene_src_query(GstBaseSrc *base, GstQuery *query) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  if (GST_QUERY_TYPE(query) == GST_QUERY_LATENCY) {
    const GstVideoInfo &info = self->p->state.info;
    if (info.fps_n <= 0) return FALSE;  /* not negotiated yet */
    const GstClockTime frame = gst_util_uint64_scale(GST_SECOND, info.fps_d, info.fps_n);
    const gboolean live = gst_base_src_is_live(base);
    gst_query_set_latency(query, live, live ? frame : 0, live ? frame : GST_CLOCK_TIME_NONE);
    return TRUE;
  }
  return GST_BASE_SRC_CLASS(uw_scene_src_parent_class)->query(base, query);
}

/* Live, like a camera: frame k is exposed over [origin + k d, origin + (k + 1) d] of
 * running time (origin: when the first frame was asked for) and pushed when its exposure
 * ends, so the source's latency is one frame, d. It is rendered before that, while the
 * exposure is under way. When rendering is slower than the frame rate the frames whose
 * exposure ended meanwhile are lost, as a camera that is not read fast enough loses
 * them: the source goes on with the frame being exposed now and says so in a QoS
 * message, so latency stays bounded instead of growing with every frame. */
static GstClockTime running_time_now(GstElement *el) {
  GstClock *clock = gst_element_get_clock(el);
  if (!clock) return GST_CLOCK_TIME_NONE;
  const GstClockTime now = gst_clock_get_time(clock), base = gst_element_get_base_time(el);
  gst_object_unref(clock);
  return now >= base ? now - base : 0;
}

/* Waits until running time `when`; FALSE when unlocked (flushing, stopping). */
static gboolean wait_until(UwSceneSrc *self, GstClockTime when) {
  GstClock *clock = gst_element_get_clock(GST_ELEMENT(self));
  if (!clock) return TRUE;
  GstClockID id = gst_clock_new_single_shot_id(clock, gst_element_get_base_time(GST_ELEMENT(self)) + when);
  gst_object_unref(clock);
  GST_OBJECT_LOCK(self);
  if (self->p->state.flushing) {
    GST_OBJECT_UNLOCK(self);
    gst_clock_id_unref(id);
    return FALSE;
  }
  self->p->state.wait_id = id;
  GST_OBJECT_UNLOCK(self);
  const GstClockReturn r = gst_clock_id_wait(id, nullptr);
  GST_OBJECT_LOCK(self);
  self->p->state.wait_id = nullptr;
  GST_OBJECT_UNLOCK(self);
  gst_clock_id_unref(id);
  return r != GST_CLOCK_UNSCHEDULED;
}

static gboolean uw_scene_src_unlock(GstBaseSrc *base) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  GST_OBJECT_LOCK(self);
  self->p->state.flushing = TRUE;
  if (self->p->state.wait_id) gst_clock_id_unschedule(self->p->state.wait_id);
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean uw_scene_src_unlock_stop(GstBaseSrc *base) {
  UwSceneSrc *self = UW_SCENE_SRC(base);
  GST_OBJECT_LOCK(self);
  self->p->state.flushing = FALSE;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

/* BGR scratch into a mapped I420/NV12 frame, every plane at its own stride. */
static void write_yuv(const cv::Mat &bgr, cv::Mat &yuv, GstVideoFrame *frame) {
  const int w = bgr.cols, h = bgr.rows;
  cv::cvtColor(bgr, yuv, cv::COLOR_BGR2YUV_I420);  /* h*3/2 rows: Y, then U, then V */
  const uint8_t *Y = yuv.data, *U = Y + (size_t) w * h, *V = U + (size_t) (w / 2) * (h / 2);
  uint8_t *d0 = (uint8_t *) GST_VIDEO_FRAME_PLANE_DATA(frame, 0);
  const int s0 = GST_VIDEO_FRAME_PLANE_STRIDE(frame, 0);
  for (int y = 0; y < h; ++y) memcpy(d0 + (size_t) y * s0, Y + (size_t) y * w, w);
  if (GST_VIDEO_FRAME_FORMAT(frame) == GST_VIDEO_FORMAT_I420) {
    for (int p = 1; p <= 2; ++p) {
      uint8_t *d = (uint8_t *) GST_VIDEO_FRAME_PLANE_DATA(frame, p);
      const int s = GST_VIDEO_FRAME_PLANE_STRIDE(frame, p);
      const uint8_t *src = p == 1 ? U : V;
      for (int y = 0; y < h / 2; ++y) memcpy(d + (size_t) y * s, src + (size_t) y * (w / 2), w / 2);
    }
  } else {  /* NV12: interleaved U, V */
    uint8_t *d = (uint8_t *) GST_VIDEO_FRAME_PLANE_DATA(frame, 1);
    const int s = GST_VIDEO_FRAME_PLANE_STRIDE(frame, 1);
    for (int y = 0; y < h / 2; ++y) {
      uint8_t *row = d + (size_t) y * s;
      const uint8_t *u = U + (size_t) y * (w / 2), *v = V + (size_t) y * (w / 2);
      for (int x = 0; x < w / 2; ++x) {
        row[2 * x] = u[x];
        row[2 * x + 1] = v[x];
      }
    }
  }
}

static void attach_truth(UwSceneSrc *self, GstBuffer *buf, const uwar::scene::FrameTruth &t) {
  SceneState &st = self->p->state;
  UwMarkerMeta *meta = uw_buffer_add_marker_meta(buf, "uwscenesrc", st.info.width, st.info.height);
  meta->flags = UW_MARKER_META_FLAG_TRUTH;
  meta->frame = t.frame;
  meta->has_camera = TRUE;
  for (int i = 0; i < 9; ++i) meta->camera_matrix[i] = t.camera_matrix.val[i];
  for (int i = 0; i < 5; ++i) meta->distortion[i] = t.distortion[i];
  for (int i = 0; i < 3; ++i) {
    meta->camera_rvec[i] = t.rvec[i];
    meta->camera_tvec[i] = t.tvec[i];
  }
  for (const auto &m : t.markers) {
    UwMarker um;
    uw_marker_init(&um);
    um.id = m.id;
    um.family = g_quark_from_string(m.family.c_str());
    for (int k = 0; k < 4; ++k) {
      um.corners[2 * k] = m.corners[k].x;
      um.corners[2 * k + 1] = m.corners[k].y;
    }
    um.visible_fraction = m.visible_fraction;
    um.distance = m.distance;
    uw_marker_meta_add_marker(meta, &um);
  }
}

static GstFlowReturn uw_scene_src_fill(GstPushSrc *src, GstBuffer *buf) {
  UwSceneSrc *self = UW_SCENE_SRC(src);
  SceneState &st = self->p->state;
  if (!st.renderer) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, ("uwscenesrc was not negotiated"), (nullptr));
    return GST_FLOW_NOT_NEGOTIATED;
  }
  if (gst_base_src_is_live(GST_BASE_SRC(src)) && !GST_CLOCK_TIME_IS_VALID(st.origin))
    st.origin = running_time_now(GST_ELEMENT(self));
  /* Paced on the clock: live, and a clock to pace on. */
  const bool clocked = GST_CLOCK_TIME_IS_VALID(st.origin);
  const guint64 t0 = uw_now_us();
  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &st.info, buf, GST_MAP_WRITE)) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("cannot map the output buffer"), (nullptr));
    return GST_FLOW_ERROR;
  }
  const GstVideoFormat fmt = GST_VIDEO_FRAME_FORMAT(&frame);
  try {
    if (fmt == GST_VIDEO_FORMAT_RGB || fmt == GST_VIDEO_FORMAT_BGR) {
      /* Straight into the frame: a view with its stride. */
      cv::Mat view = uw_plane_view(&frame, 0);
      st.renderer->render(st.frame, view, st.truth, fmt == GST_VIDEO_FORMAT_RGB);
    } else {
      st.renderer->render(st.frame, st.bgr, st.truth);
      if (fmt == GST_VIDEO_FORMAT_BGRx) {
        cv::Mat view = uw_plane_view(&frame, 0);
        cv::cvtColor(st.bgr, view, cv::COLOR_BGR2BGRA);
      } else {
        write_yuv(st.bgr, st.yuv, &frame);
      }
    }
  } catch (const std::exception &e) {  /* cv::Exception, bad_alloc */
    gst_video_frame_unmap(&frame);
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("rendering frame %" G_GUINT64_FORMAT " failed: %s",
                      st.frame, e.what()), (nullptr));
    return GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&frame);

  GstClockTime pts = gst_util_uint64_scale(st.frame, st.info.fps_d * GST_SECOND, st.info.fps_n);
  GstClockTime next = gst_util_uint64_scale(st.frame + 1, st.info.fps_d * GST_SECOND, st.info.fps_n);
  if (clocked) {
    pts += st.origin;
    next += st.origin;
  }
  GST_BUFFER_PTS(buf) = pts;
  GST_BUFFER_DTS(buf) = pts;  /* raw video: decode order is display order */
  GST_BUFFER_DURATION(buf) = next - pts;
  GST_BUFFER_OFFSET(buf) = st.frame;
  GST_BUFFER_OFFSET_END(buf) = st.frame + 1;
  attach_truth(self, buf, st.truth);
  if (st.truth_file.is_open()) {
    std::string line = uwar::scene::truth_json(st.truth, (int64_t) pts);
    line += '\n';
    try {
      st.truth_file.write(line);
    } catch (const std::exception &e) {  /* a full disk: the truth would be lost */
      GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("%s", e.what()), (nullptr));
      st.truth_file.close_quietly();
      return GST_FLOW_ERROR;
    }
  }
  ++st.frame;
  ++st.rendered;
  uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
  if (clocked) {
    /* Pushed when its exposure ends. */
    if (!wait_until(self, next)) return GST_FLOW_FLUSHING;
    const GstClockTime now = running_time_now(GST_ELEMENT(self));
    const GstClockTime d = next - pts;
    if (GST_CLOCK_TIME_IS_VALID(now) && d > 0 && now > next + d) {
      /* The next frame's exposure is over already: go on with the one under way. */
      const guint64 current = (now - st.origin) / d;
      const guint64 lost = current - st.frame;
      st.skipped += lost;
      GST_DEBUG_OBJECT(self, "behind the clock: %" G_GUINT64_FORMAT " frames lost", lost);
      GstMessage *qos = gst_message_new_qos(GST_OBJECT(self), TRUE, now, GST_CLOCK_TIME_NONE,
                                            next, d * lost);
      gst_message_set_qos_stats(qos, GST_FORMAT_BUFFERS, st.rendered, st.skipped);
      gst_element_post_message(GST_ELEMENT(self), qos);
      st.frame = current;
    }
  }
  return GST_FLOW_OK;
}

static void uw_scene_src_class_init(UwSceneSrcClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseSrcClass *base_class = GST_BASE_SRC_CLASS(klass);
  gobject_class->finalize = uw_scene_src_finalize;
  base_class->start = uw_scene_src_start;
  base_class->stop = uw_scene_src_stop;
  base_class->fixate = uw_scene_src_fixate;
  base_class->set_caps = uw_scene_src_set_caps;
  base_class->unlock = uw_scene_src_unlock;
  base_class->unlock_stop = uw_scene_src_unlock_stop;
  base_class->query = uw_scene_src_query;
  GST_PUSH_SRC_CLASS(klass)->fill = uw_scene_src_fill;

  uw::install(gobject_class, table(), [](GObject *o) { return &UW_SCENE_SRC(o)->p->settings; },
              uw_scene_src_on_set);

  gst_element_class_add_static_pad_template(element_class, &src_template);
  gst_element_class_set_static_metadata(element_class, "Synthetic underwater marker scene",
      "Source/Video", "Renders marker targets under water (attenuation, backscatter, blur, snow, noise) "
      "with exact ground truth on every buffer", "uwar developers");
  GST_DEBUG_CATEGORY_INIT(uw_scene_src_debug, "uwscenesrc", 0, "uwar synthetic underwater scene");
}

GST_ELEMENT_REGISTER_DEFINE(uwscenesrc, "uwscenesrc", GST_RANK_NONE, UW_TYPE_SCENE_SRC);
