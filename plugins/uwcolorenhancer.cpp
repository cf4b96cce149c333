#include "uwcolorenhancer.h"

#include <opencv2/imgproc.hpp>

#include "uwar/imgproc/yuv420.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"

GST_DEBUG_CATEGORY_STATIC(uw_color_enhancer_debug);
#define GST_CAT_DEFAULT uw_color_enhancer_debug

/* Every format the detectors take, so decode -> enhance -> detect needs no videoconvert. */
#define UW_COLOR_ENHANCER_FORMATS UW_PACKED_RGB_FORMATS ", " UW_LUMA_FORMATS

namespace {

struct State;
/* Picked once per caps in set_info: packed in place, or through the RGB scratch. */
using RunFn = gboolean (*)(UwColorEnhancer *self, State &st, GstVideoFrame *frame,
                           std::string *error);

struct State {
  RunFn run = nullptr;
  GstVideoFormat format = GST_VIDEO_FORMAT_UNKNOWN;
  uwar::imgproc::PackedLayout layout;
  /* I420/NV12 at even sizes: OpenCV's SIMD conversions to and from rgb_scratch. */
  uwar::imgproc::Yuv420Rgb yuv;
  cv::Mat rgb_scratch;
  /* I420/NV12 at odd sizes (OpenCV cannot): GstVideoConverter to and from rgb_buffer. */
  GstVideoConverter *to_rgb = nullptr, *from_rgb = nullptr;
  GstVideoInfo rgb_info;
  GstBuffer *rgb_buffer = nullptr;

  void clear_conversion() {
    if (to_rgb) gst_video_converter_free(to_rgb);
    if (from_rgb) gst_video_converter_free(from_rgb);
    if (rgb_buffer) gst_buffer_unref(rgb_buffer);
    to_rgb = from_rgb = nullptr;
    rgb_buffer = nullptr;
  }
  ~State() { clear_conversion(); }
};

}  // namespace

typedef struct {
  State *state; /* streaming thread */
} UwColorEnhancerPrivate;

G_DEFINE_ABSTRACT_TYPE_WITH_CODE(UwColorEnhancer, uw_color_enhancer, GST_TYPE_VIDEO_FILTER,
    G_ADD_PRIVATE(UwColorEnhancer)
    GST_DEBUG_CATEGORY_INIT(uw_color_enhancer_debug, "uwcolorenhancer", 0,
                            "uwar colour enhancer base"));

static State &state_of(UwColorEnhancer *self) {
  return *static_cast<UwColorEnhancerPrivate *>(uw_color_enhancer_get_instance_private(self))->state;
}

GstVideoFormat uw_color_enhancer_get_format(UwColorEnhancer *self) { return state_of(self).format; }

static void uw_color_enhancer_init(UwColorEnhancer *self) {
  static_cast<UwColorEnhancerPrivate *>(uw_color_enhancer_get_instance_private(self))->state =
      new State();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
}

static void uw_color_enhancer_finalize(GObject *object) {
  delete &state_of(UW_COLOR_ENHANCER(object));
  G_OBJECT_CLASS(uw_color_enhancer_parent_class)->finalize(object);
}

static gboolean run_packed(UwColorEnhancer *self, State &st, GstVideoFrame *frame,
                           std::string *error) {
  cv::Mat image = uw_plane_view(frame, 0);
  return UW_COLOR_ENHANCER_GET_CLASS(self)->process(self, image, st.layout, error);
}

static uwar::imgproc::Yuv420Views yuv_views(GstVideoFrame *frame) {
  uwar::imgproc::Yuv420Views v;
  v.y = uw_plane_view(frame, 0);
  switch (GST_VIDEO_FRAME_FORMAT(frame)) {
    case GST_VIDEO_FORMAT_NV12: case GST_VIDEO_FORMAT_NV21:
      v.uv = uw_plane_view(frame, 1);
      v.v_first = GST_VIDEO_FRAME_FORMAT(frame) == GST_VIDEO_FORMAT_NV21;
      break;
    case GST_VIDEO_FORMAT_YV12:  /* V is plane 1 */
      v.v = uw_plane_view(frame, 1);
      v.u = uw_plane_view(frame, 2);
      break;
    default:
      v.u = uw_plane_view(frame, 1);
      v.v = uw_plane_view(frame, 2);
      break;
  }
  return v;
}

/* GRAY8: the algorithm runs on the grey image as RGB with R = G = B (its colour maths then
 * reduces to what it does to brightness), and the result's BT.601 luma is written back. */
static gboolean run_gray(UwColorEnhancer *self, State &st, GstVideoFrame *frame, std::string *error) {
  cv::Mat gray = uw_plane_view(frame, 0);
  cv::cvtColor(gray, st.rgb_scratch, cv::COLOR_GRAY2RGB);
  if (!UW_COLOR_ENHANCER_GET_CLASS(self)->process(self, st.rgb_scratch, st.layout, error)) return FALSE;
  cv::cvtColor(st.rgb_scratch, gray, cv::COLOR_RGB2GRAY);  /* same size and type: into the frame */
  return TRUE;
}

static gboolean run_yuv420(UwColorEnhancer *self, State &st, GstVideoFrame *frame, std::string *error) {
  uwar::imgproc::Yuv420Views planes = yuv_views(frame);
  st.yuv.to_rgb(planes, st.rgb_scratch);
  if (!UW_COLOR_ENHANCER_GET_CLASS(self)->process(self, st.rgb_scratch, st.layout, error)) return FALSE;
  st.yuv.from_rgb(st.rgb_scratch, planes);
  return TRUE;
}

static gboolean run_converted(UwColorEnhancer *self, State &st, GstVideoFrame *frame,
                              std::string *error) {
  GstVideoFrame rgb;
  if (!gst_video_frame_map(&rgb, &st.rgb_info, st.rgb_buffer, GST_MAP_READWRITE)) {
    *error = "could not map the RGB scratch frame";
    return FALSE;
  }
  gst_video_converter_frame(st.to_rgb, frame, &rgb);
  cv::Mat image = uw_plane_view(&rgb, 0);
  gboolean ok = UW_COLOR_ENHANCER_GET_CLASS(self)->process(self, image, st.layout, error);
  if (ok) gst_video_converter_frame(st.from_rgb, &rgb, frame);
  gst_video_frame_unmap(&rgb);
  return ok;
}

static GstStructure *converter_options() {
  /* One thread (the pipeline has other elements to run) and no dithering: the round
   * trip should change the image as little as possible. */
  return gst_structure_new("options",
      GST_VIDEO_CONVERTER_OPT_THREADS, G_TYPE_UINT, 1u,
      GST_VIDEO_CONVERTER_OPT_DITHER_METHOD, GST_TYPE_VIDEO_DITHER_METHOD, GST_VIDEO_DITHER_NONE,
      NULL);
}

/* The subclass's check of its settings; posts RESOURCE/SETTINGS when they cannot work. */
static gboolean check_settings(UwColorEnhancer *self, int width, int height) {
  UwColorEnhancerClass *klass = UW_COLOR_ENHANCER_GET_CLASS(self);
  if (!klass->check) return TRUE;
  std::string error;
  GST_OBJECT_LOCK(self);
  const gboolean ok = klass->check(self, width, height, &error);
  GST_OBJECT_UNLOCK(self);
  return uw_settings_checked(GST_ELEMENT(self), ok, error, width);
}

static gboolean uw_color_enhancer_set_info(GstVideoFilter *filter, GstCaps *incaps,
    GstVideoInfo *in_info, GstCaps *outcaps, GstVideoInfo *out_info) {
  UwColorEnhancer *self = UW_COLOR_ENHANCER(filter);
  if (!check_settings(self, GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info))) return FALSE;
  State &st = state_of(self);
  st.clear_conversion();
  st.format = GST_VIDEO_INFO_FORMAT(in_info);
  if (uw_packed_layout(in_info, &st.layout)) {
    st.run = run_packed;
    return TRUE;
  }
  const bool yuv420 = st.format == GST_VIDEO_FORMAT_I420 || st.format == GST_VIDEO_FORMAT_YV12 ||
                      st.format == GST_VIDEO_FORMAT_NV12 || st.format == GST_VIDEO_FORMAT_NV21;
  if (st.format == GST_VIDEO_FORMAT_GRAY8) {
    st.layout = uwar::imgproc::PackedLayout{3, 0, 1, 2};
    st.run = run_gray;
    return TRUE;
  }
  if (!yuv420 && st.format != GST_VIDEO_FORMAT_Y42B && st.format != GST_VIDEO_FORMAT_Y444) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL),
                      ("unsupported format %s", gst_video_format_to_string(st.format)));
    return FALSE;
  }
  gst_video_info_set_format(&st.rgb_info, GST_VIDEO_FORMAT_RGB, GST_VIDEO_INFO_WIDTH(in_info),
                            GST_VIDEO_INFO_HEIGHT(in_info));
  /* The converter wants the same rate and aspect on both sides. */
  st.rgb_info.fps_n = in_info->fps_n;
  st.rgb_info.fps_d = in_info->fps_d;
  st.rgb_info.par_n = in_info->par_n;
  st.rgb_info.par_d = in_info->par_d;
  st.rgb_info.interlace_mode = in_info->interlace_mode;
  st.layout = uwar::imgproc::PackedLayout{3, 0, 1, 2};
  if (yuv420 && uwar::imgproc::Yuv420Rgb::supported(GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info))) {
    st.run = run_yuv420;
    return TRUE;
  }
  /* Y42B, Y444 and odd-sized 4:2:0 (OpenCV converts neither): GstVideoConverter, told to read the frame as BT.601 limited range like
   * the OpenCV path, so both give the same RGB; the caps are not changed. */
  GstVideoInfo yuv_info = *in_info;
  yuv_info.colorimetry.matrix = GST_VIDEO_COLOR_MATRIX_BT601;
  yuv_info.colorimetry.range = GST_VIDEO_COLOR_RANGE_16_235;
  st.rgb_info.colorimetry = yuv_info.colorimetry;
  st.rgb_info.colorimetry.matrix = GST_VIDEO_COLOR_MATRIX_RGB;
  st.rgb_info.colorimetry.range = GST_VIDEO_COLOR_RANGE_0_255;
  st.to_rgb = gst_video_converter_new(&yuv_info, &st.rgb_info, converter_options());
  st.from_rgb = gst_video_converter_new(&st.rgb_info, &yuv_info, converter_options());
  st.rgb_buffer = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&st.rgb_info), NULL);
  if (!st.to_rgb || !st.from_rgb || !st.rgb_buffer) {
    st.clear_conversion();
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL),
                      ("cannot convert %s to RGB", gst_video_format_to_string(st.format)));
    return FALSE;
  }
  st.run = run_converted;
  return TRUE;
}

static void reset(UwColorEnhancer *self) {
  UwColorEnhancerClass *klass = UW_COLOR_ENHANCER_GET_CLASS(self);
  if (klass->reset) klass->reset(self);
}

static gboolean uw_color_enhancer_start(GstBaseTransform *trans) {
  if (!check_settings(UW_COLOR_ENHANCER(trans), 0, 0)) return FALSE;
  reset(UW_COLOR_ENHANCER(trans));
  return TRUE;
}

static gboolean uw_color_enhancer_stop(GstBaseTransform *trans) {
  state_of(UW_COLOR_ENHANCER(trans)).clear_conversion();
  return TRUE;
}

static gboolean uw_color_enhancer_sink_event(GstBaseTransform *trans, GstEvent *event) {
  if (GST_EVENT_TYPE(event) == GST_EVENT_FLUSH_STOP || GST_EVENT_TYPE(event) == GST_EVENT_STREAM_START)
    reset(UW_COLOR_ENHANCER(trans));
  return GST_BASE_TRANSFORM_CLASS(uw_color_enhancer_parent_class)->sink_event(trans, event);
}

/* Runs for every buffer, also in passthrough: sync the controlled properties, copy the
 * settings once, and switch passthrough on an identity setting. */
static void uw_color_enhancer_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  UwColorEnhancer *self = UW_COLOR_ENHANCER(trans);
  const guint64 t0 = uw_now_us();
  GstClockTime ts = gst_segment_to_stream_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
  if (GST_CLOCK_TIME_IS_VALID(ts)) gst_object_sync_values(GST_OBJECT(self), ts);
  UwColorEnhancerClass *klass = UW_COLOR_ENHANCER_GET_CLASS(self);
  gboolean identity = FALSE;
  GST_OBJECT_LOCK(self);
  if (klass->snapshot) identity = klass->snapshot(self);
  GST_OBJECT_UNLOCK(self);
  if (identity != gst_base_transform_is_passthrough(trans)) {
    GST_DEBUG_OBJECT(self, "passthrough %d", identity);
    gst_base_transform_set_passthrough(trans, identity);
  }
  /* Passthrough does no work; still record the element when the buffer is ours. */
  if (identity && gst_buffer_is_writable(buf))
    uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
}

static GstFlowReturn uw_color_enhancer_transform_frame_ip(GstVideoFilter *filter,
                                                          GstVideoFrame *frame) {
  UwColorEnhancer *self = UW_COLOR_ENHANCER(filter);
  State &st = state_of(self);
  const guint64 t0 = uw_now_us();
  std::string error;
  gboolean ok = FALSE;
  try {
    ok = st.run(self, st, frame, &error);
  } catch (const std::exception &e) {
    error = e.what();
  }
  if (!ok) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("%s", error.c_str()),
                      ("%s failed on a %dx%d frame", GST_OBJECT_NAME(self),
                       GST_VIDEO_FRAME_WIDTH(frame), GST_VIDEO_FRAME_HEIGHT(frame)));
    return GST_FLOW_ERROR;
  }
  uw_buffer_add_timing(frame->buffer, GST_OBJECT_NAME(self), uw_now_us() - t0);
  return GST_FLOW_OK;
}

static gboolean uw_color_enhancer_transform_meta(GstBaseTransform *trans, GstBuffer *outbuf,
                                                 GstMeta *meta, GstBuffer *inbuf) {
  if (uw_is_uwar_meta(meta)) return TRUE;
  return GST_BASE_TRANSFORM_CLASS(uw_color_enhancer_parent_class)->transform_meta(trans, outbuf,
                                                                                   meta, inbuf);
}

static void uw_color_enhancer_class_init(UwColorEnhancerClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  GstVideoFilterClass *filter_class = GST_VIDEO_FILTER_CLASS(klass);
  gobject_class->finalize = uw_color_enhancer_finalize;

  uw_add_video_pad_templates(element_class, UW_COLOR_ENHANCER_FORMATS);

  trans_class->start = GST_DEBUG_FUNCPTR(uw_color_enhancer_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(uw_color_enhancer_stop);
  trans_class->sink_event = GST_DEBUG_FUNCPTR(uw_color_enhancer_sink_event);
  trans_class->before_transform = GST_DEBUG_FUNCPTR(uw_color_enhancer_before_transform);
  trans_class->transform_meta = GST_DEBUG_FUNCPTR(uw_color_enhancer_transform_meta);
  trans_class->passthrough_on_same_caps = FALSE;
  trans_class->transform_ip_on_passthrough = FALSE;
  filter_class->set_info = GST_DEBUG_FUNCPTR(uw_color_enhancer_set_info);
  filter_class->transform_frame_ip = GST_DEBUG_FUNCPTR(uw_color_enhancer_transform_frame_ip);

  gst_type_mark_as_plugin_api(UW_TYPE_COLOR_ENHANCER, (GstPluginAPIFlags) 0);
}
