#include "uwyenhancer.h"

#include "uwar/enhance/filters.hpp"
#include "uwcommon.h"
#include "uwenhancer.h"
#include "uwrgbframe.h"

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
  UwRgbFrame rgb;    /* subclasses with process_color: the frame as packed RGB */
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

static gboolean process_color_cb(void *data, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                                 std::string *error) {
  UwYEnhancer *self = static_cast<UwYEnhancer *>(data);
  return UW_Y_ENHANCER_GET_CLASS(self)->process_color(self, image, layout, error);
}

static gboolean check_settings(UwYEnhancer *self, int width, int height) {
  return uw_enhancer_check_settings(self, UW_Y_ENHANCER_GET_CLASS(self)->check, width, height);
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
  std::string error;
  if (UW_Y_ENHANCER_GET_CLASS(self)->process_color && !st.rgb.set_info(in_info, &error)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL), ("%s", error.c_str()));
    return FALSE;
  }
  return TRUE;
}

static gboolean uw_y_enhancer_stop(GstBaseTransform *trans) {
  state_of(UW_Y_ENHANCER(trans)).rgb.clear();
  return TRUE;
}

static void uw_y_enhancer_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  uw_enhancer_before_transform(UW_Y_ENHANCER(trans), buf, UW_Y_ENHANCER_GET_CLASS(trans)->snapshot);
}

static GstFlowReturn uw_y_enhancer_transform_frame_ip(GstVideoFilter *filter, GstVideoFrame *frame) {
  UwYEnhancer *self = UW_Y_ENHANCER(filter);
  State &st = state_of(self);
  UwYEnhancerClass *klass = UW_Y_ENHANCER_GET_CLASS(self);
  const bool color = klass->process_color && klass->needs_color && klass->needs_color(self);
  return uw_enhancer_transform_frame(filter, frame, [&](std::string *error) {
    return color ? st.rgb.run(frame, process_color_cb, self, error) : st.run(self, st, frame, error);
  });
}

static gboolean uw_y_enhancer_transform_meta(GstBaseTransform *trans, GstBuffer *outbuf, GstMeta *meta,
                                             GstBuffer *inbuf) {
  return uw_enhancer_transform_meta(GST_BASE_TRANSFORM_CLASS(uw_y_enhancer_parent_class), trans, outbuf, meta, inbuf);
}

static void uw_y_enhancer_class_init(UwYEnhancerClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  GstVideoFilterClass *filter_class = GST_VIDEO_FILTER_CLASS(klass);
  gobject_class->finalize = uw_y_enhancer_finalize;

  uw_add_video_pad_templates(element_class, UW_LUMA_FORMATS ", " UW_PACKED_RGB_FORMATS);

  trans_class->start = GST_DEBUG_FUNCPTR(uw_y_enhancer_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(uw_y_enhancer_stop);
  trans_class->before_transform = GST_DEBUG_FUNCPTR(uw_y_enhancer_before_transform);
  trans_class->transform_meta = GST_DEBUG_FUNCPTR(uw_y_enhancer_transform_meta);
  trans_class->passthrough_on_same_caps = FALSE;
  trans_class->transform_ip_on_passthrough = FALSE;
  filter_class->set_info = GST_DEBUG_FUNCPTR(uw_y_enhancer_set_info);
  filter_class->transform_frame_ip = GST_DEBUG_FUNCPTR(uw_y_enhancer_transform_frame_ip);

  gst_type_mark_as_plugin_api(UW_TYPE_Y_ENHANCER, (GstPluginAPIFlags) 0);
}
