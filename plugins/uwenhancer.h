/* What the two enhancer base classes (UwColorEnhancer, UwYEnhancer) share: the per-frame
 * settings copy and passthrough switch, the settings check at start and caps, the run of a
 * frame with its error and timing, and the metas carried over. Each base passes its
 * subclass's virtual functions. */
#pragma once

#include <exception>
#include <string>

#include <gst/base/gstbasetransform.h>
#include <gst/video/gstvideofilter.h>

#include "uwar/uwarmeta.h"
#include "uwcommon.h"

/* GParamFlags for an enhancer's properties: read-write, changeable while PLAYING,
 * controllable. */
#define UW_ENHANCER_PARAM_FLAGS                                                     \
  ((GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING | \
                  GST_PARAM_CONTROLLABLE))

/* The subclass's check of its settings (w x h: the caps' size, 0 x 0 at start), under the
 * object lock; posts RESOURCE/SETTINGS when they cannot work. No check: TRUE. */
template <typename Self>
gboolean uw_enhancer_check_settings(Self *self, gboolean (*check)(Self *, int, int, std::string *), int width,
                                    int height) {
  if (!check) return TRUE;
  std::string error;
  GST_OBJECT_LOCK(self);
  const gboolean ok = check(self, width, height, &error);
  GST_OBJECT_UNLOCK(self);
  return uw_settings_checked(GST_ELEMENT(self), ok, error, width);
}

/* before_transform: runs for every buffer, also in passthrough. Syncs the controlled
 * properties to the buffer's stream time, lets the subclass copy its settings once (object
 * lock held), and switches passthrough when they are an identity. */
template <typename Self>
void uw_enhancer_before_transform(Self *self, GstBuffer *buf, gboolean (*snapshot)(Self *)) {
  GstBaseTransform *trans = GST_BASE_TRANSFORM(self);
  const guint64 t0 = uw_now_us();
  GstClockTime ts = gst_segment_to_stream_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
  if (GST_CLOCK_TIME_IS_VALID(ts)) gst_object_sync_values(GST_OBJECT(self), ts);
  gboolean identity = FALSE;
  GST_OBJECT_LOCK(self);
  if (snapshot) identity = snapshot(self);
  GST_OBJECT_UNLOCK(self);
  if (identity != gst_base_transform_is_passthrough(trans)) {
    GST_DEBUG_OBJECT(self, "passthrough %d", identity);
    gst_base_transform_set_passthrough(trans, identity);
  }
  /* Passthrough does no work; still record the element when the buffer is ours. */
  if (identity && gst_buffer_is_writable(buf))
    uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), uw_now_us() - t0);
}

/* transform_frame_ip: @run(&error) enhances the frame; a FALSE or an exception fails the
 * stream (STREAM/FAILED) with its message, success appends the element's time. */
template <typename Run>
GstFlowReturn uw_enhancer_transform_frame(GstVideoFilter *filter, GstVideoFrame *frame, Run run) {
  const guint64 t0 = uw_now_us();
  std::string error;
  gboolean ok = FALSE;
  try {
    ok = run(&error);
  } catch (const std::exception &e) {
    error = e.what();
  }
  if (!ok) {
    GST_ELEMENT_ERROR(filter, STREAM, FAILED, ("%s", error.c_str()),
                      ("%s failed on a %dx%d frame", GST_OBJECT_NAME(filter), GST_VIDEO_FRAME_WIDTH(frame),
                       GST_VIDEO_FRAME_HEIGHT(frame)));
    return GST_FLOW_ERROR;
  }
  uw_buffer_add_timing(frame->buffer, GST_OBJECT_NAME(filter), uw_now_us() - t0);
  return GST_FLOW_OK;
}

/* transform_meta: uwar's own metas always, others as @parent_class decides. */
static inline gboolean uw_enhancer_transform_meta(GstBaseTransformClass *parent_class, GstBaseTransform *trans,
                                                  GstBuffer *outbuf, GstMeta *meta, GstBuffer *inbuf) {
  if (uw_is_uwar_meta(meta)) return TRUE;
  return parent_class->transform_meta(trans, outbuf, meta, inbuf);
}
