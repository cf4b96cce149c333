#include "uwyenhancer.h"

#include "uwar/enhance/filters.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"

GST_DEBUG_CATEGORY_STATIC(uw_y_enhancer_debug);
#define GST_CAT_DEFAULT uw_y_enhancer_debug

namespace {

struct State;
/* Picked once per caps in set_info: the luma plane in place, or packed through Y. */
using RunFn = gboolean (*)(UwYEnhancer *self, State &st, GstVideoFrame *frame, std::string *error);

struct State {
  RunFn run = nullptr;
  uwar::imgproc::PackedLayout layout;
  cv::Mat y_scratch; /* packed formats: the luma, reused across frames */
};

}  // namespace

typedef struct {
  State *state; /* streaming thread */
} UwYEnhancerPrivate;

G_DEFINE_ABSTRACT_TYPE_WITH_CODE(UwYEnhancer, uw_y_enhancer, GST_TYPE_VIDEO_FILTER,
    G_ADD_PRIVATE(UwYEnhancer)
    GST_DEBUG_CATEGORY_INIT(uw_y_enhancer_debug, "uwyenhancer", 0, "uwar luma enhancer base"));

static State &state_of(UwYEnhancer *self) {
  return *static_cast<UwYEnhancerPrivate *>(uw_y_enhancer_get_instance_private(self))->state;
}

static void uw_y_enhancer_init(UwYEnhancer *self) {
  static_cast<UwYEnhancerPrivate *>(uw_y_enhancer_get_instance_private(self))->state = new State();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
}

static void uw_y_enhancer_finalize(GObject *object) {
  delete &state_of(UW_Y_ENHANCER(object));
  G_OBJECT_CLASS(uw_y_enhancer_parent_class)->finalize(object);
}

static gboolean run_luma_plane(UwYEnhancer *self, State &, GstVideoFrame *frame, std::string *error) {
  cv::Mat y = uw_plane_view(frame, 0);
  return UW_Y_ENHANCER_GET_CLASS(self)->process(self, y, error);
}

static gboolean run_packed(UwYEnhancer *self, State &st, GstVideoFrame *frame, std::string *error) {
  cv::Mat packed = uw_plane_view(frame, 0);
  uwar::enhance::packed_luma(packed, st.layout, st.y_scratch);
  if (!UW_Y_ENHANCER_GET_CLASS(self)->process(self, st.y_scratch, error)) return FALSE;
  uwar::enhance::apply_luma_change(packed, st.layout, st.y_scratch);
  return TRUE;
}

/* The subclass's check of its settings; posts RESOURCE/SETTINGS when they cannot work. */
static gboolean check_settings(UwYEnhancer *self, int width, int height) {
  UwYEnhancerClass *klass = UW_Y_ENHANCER_GET_CLASS(self);
  if (!klass->check) return TRUE;
  std::string error;
  GST_OBJECT_LOCK(self);
  const gboolean ok = klass->check(self, width, height, &error);
  GST_OBJECT_UNLOCK(self);
  return uw_settings_checked(GST_ELEMENT(self), ok, error, width);
}

static gboolean uw_y_enhancer_start(GstBaseTransform *trans) {
  return check_settings(UW_Y_ENHANCER(trans), 0, 0);
}

static gboolean uw_y_enhancer_set_info(GstVideoFilter *filter, GstCaps *incaps, GstVideoInfo *in_info,
                                       GstCaps *outcaps, GstVideoInfo *out_info) {
  UwYEnhancer *self = UW_Y_ENHANCER(filter);
  if (!check_settings(self, GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info))) return FALSE;
  State &st = state_of(self);
  const GstVideoFormat format = GST_VIDEO_INFO_FORMAT(in_info);
  if (uw_format_has_luma_plane(format)) {
    st.run = run_luma_plane;
    st.y_scratch.release();
  } else if (uw_packed_layout(in_info, &st.layout)) {
    st.run = run_packed;
  } else {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL),
                      ("unsupported format %s", gst_video_format_to_string(format)));
    return FALSE;
  }
  return TRUE;
}

/* Runs for every buffer, also in passthrough: sync the controlled properties, copy the
 * settings once, and switch passthrough on an identity setting. */
static void uw_y_enhancer_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  UwYEnhancer *self = UW_Y_ENHANCER(trans);
  const guint64 t0 = uw_now_us();
  GstClockTime ts = gst_segment_to_stream_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
  if (GST_CLOCK_TIME_IS_VALID(ts)) gst_object_sync_values(GST_OBJECT(self), ts);
  gboolean identity;
  GST_OBJECT_LOCK(self);
  identity = UW_Y_ENHANCER_GET_CLASS(self)->snapshot(self);
  GST_OBJECT_UNLOCK(self);
  if (identity != gst_base_transform_is_passthrough(trans)) {
    GST_DEBUG_OBJECT(self, "passthrough %d", identity);
    gst_base_transform_set_passthrough(trans, identity);
  }
  /* Passthrough does no work; still record the element when the buffer is ours. */
  if (identity && gst_buffer_is_writable(buf))
    uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
}

static GstFlowReturn uw_y_enhancer_transform_frame_ip(GstVideoFilter *filter, GstVideoFrame *frame) {
  UwYEnhancer *self = UW_Y_ENHANCER(filter);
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

static gboolean uw_y_enhancer_transform_meta(GstBaseTransform *trans, GstBuffer *outbuf, GstMeta *meta,
                                             GstBuffer *inbuf) {
  if (uw_is_uwar_meta(meta)) return TRUE;
  return GST_BASE_TRANSFORM_CLASS(uw_y_enhancer_parent_class)->transform_meta(trans, outbuf, meta, inbuf);
}

static void uw_y_enhancer_class_init(UwYEnhancerClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  GstVideoFilterClass *filter_class = GST_VIDEO_FILTER_CLASS(klass);
  gobject_class->finalize = uw_y_enhancer_finalize;

  uw_add_video_pad_templates(element_class, UW_LUMA_FORMATS ", " UW_PACKED_RGB_FORMATS);

  trans_class->start = GST_DEBUG_FUNCPTR(uw_y_enhancer_start);
  trans_class->before_transform = GST_DEBUG_FUNCPTR(uw_y_enhancer_before_transform);
  trans_class->transform_meta = GST_DEBUG_FUNCPTR(uw_y_enhancer_transform_meta);
  trans_class->passthrough_on_same_caps = FALSE;
  trans_class->transform_ip_on_passthrough = FALSE;
  filter_class->set_info = GST_DEBUG_FUNCPTR(uw_y_enhancer_set_info);
  filter_class->transform_frame_ip = GST_DEBUG_FUNCPTR(uw_y_enhancer_transform_frame_ip);

  gst_type_mark_as_plugin_api(UW_TYPE_Y_ENHANCER, (GstPluginAPIFlags) 0);
}
