#include "uwcolorenhancer.h"

#include "uwcommon.h"
#include "uwenhancer.h"
#include "uwrgbframe.h"

GST_DEBUG_CATEGORY_STATIC(uw_color_enhancer_debug);
#define GST_CAT_DEFAULT uw_color_enhancer_debug

/* Every format the detectors take, so decode -> enhance -> detect needs no videoconvert. */
#define UW_COLOR_ENHANCER_FORMATS UW_PACKED_RGB_FORMATS ", " UW_LUMA_FORMATS

namespace {

struct State {
  UwRgbFrame rgb; /* the frame as packed RGB, in place (uwrgbframe.h) */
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

static void uw_color_enhancer_init(UwColorEnhancer *self) {
  static_cast<UwColorEnhancerPrivate *>(uw_color_enhancer_get_instance_private(self))->state =
      new State();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
}

static void uw_color_enhancer_finalize(GObject *object) {
  delete &state_of(UW_COLOR_ENHANCER(object));
  G_OBJECT_CLASS(uw_color_enhancer_parent_class)->finalize(object);
}

static gboolean process_cb(void *data, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                           std::string *error) {
  UwColorEnhancer *self = static_cast<UwColorEnhancer *>(data);
  return UW_COLOR_ENHANCER_GET_CLASS(self)->process(self, image, layout, error);
}

static gboolean check_settings(UwColorEnhancer *self, int width, int height) {
  return uw_enhancer_check_settings(self, UW_COLOR_ENHANCER_GET_CLASS(self)->check, width, height);
}

static gboolean uw_color_enhancer_set_info(GstVideoFilter *filter, GstCaps *incaps,
    GstVideoInfo *in_info, GstCaps *outcaps, GstVideoInfo *out_info) {
  UwColorEnhancer *self = UW_COLOR_ENHANCER(filter);
  if (!check_settings(self, GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info))) return FALSE;
  std::string error;
  if (!state_of(self).rgb.set_info(in_info, &error)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL), ("%s", error.c_str()));
    return FALSE;
  }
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
  state_of(UW_COLOR_ENHANCER(trans)).rgb.clear();
  return TRUE;
}

static gboolean uw_color_enhancer_sink_event(GstBaseTransform *trans, GstEvent *event) {
  if (GST_EVENT_TYPE(event) == GST_EVENT_FLUSH_STOP || GST_EVENT_TYPE(event) == GST_EVENT_STREAM_START)
    reset(UW_COLOR_ENHANCER(trans));
  return GST_BASE_TRANSFORM_CLASS(uw_color_enhancer_parent_class)->sink_event(trans, event);
}

static void uw_color_enhancer_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  uw_enhancer_before_transform(UW_COLOR_ENHANCER(trans), buf, UW_COLOR_ENHANCER_GET_CLASS(trans)->snapshot);
}

static GstFlowReturn uw_color_enhancer_transform_frame_ip(GstVideoFilter *filter, GstVideoFrame *frame) {
  UwColorEnhancer *self = UW_COLOR_ENHANCER(filter);
  State &st = state_of(self);
  return uw_enhancer_transform_frame(filter, frame, [&](std::string *error) { return st.rgb.run(frame, process_cb, self, error); });
}

static gboolean uw_color_enhancer_transform_meta(GstBaseTransform *trans, GstBuffer *outbuf, GstMeta *meta,
                                                 GstBuffer *inbuf) {
  return uw_enhancer_transform_meta(GST_BASE_TRANSFORM_CLASS(uw_color_enhancer_parent_class), trans, outbuf, meta,
                                    inbuf);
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
