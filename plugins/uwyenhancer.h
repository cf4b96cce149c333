/* UwYEnhancer: the base class of the luma enhancers (uwgaussian, uwmedian, uwbilateral,
 * uwhisteq, uwclahe, uwdeblur).
 *
 * Caps: the luma-plane formats (GRAY8, I420, YV12, NV12, NV21, Y42B, Y444), processed in
 * place on a view of plane 0 (stride honoured, chroma untouched, same memory), and the
 * packed RGB formats, processed through their BT.601 luma: Y goes into a scratch plane,
 * is enhanced, and the change of Y is added back to R, G and B (the same as YCbCr ->
 * new Y -> RGB; see uwar::enhance::apply_luma_change). The per-format function is
 * picked once in set_info.
 *
 * A subclass supplies:
 *   - snapshot(): called once per frame with the object lock held, after the controller
 *     synced the properties: copy the settings process() will use. Return TRUE when they
 *     are an identity (e.g. sigma 0); the element then goes passthrough.
 *   - check() (optional): refuse impossible settings at start and at caps.
 *   - process(): enhance the 8-bit single-channel view in place. Streaming thread, no
 *     lock held. Return FALSE and set *error to fail the stream with that message.
 *   - needs_color() and process_color() (optional, together; uwauto's colour arms): when
 *     needs_color() returns TRUE for a frame (streaming thread, after snapshot), the frame is
 *     given to process_color() as packed RGB instead of its luma to process(), through the
 *     colour enhancers' own conversion (UwRgbFrame, uwrgbframe.h: in place on packed RGB, the
 *     SIMD BT.601 round trip on 4:2:0, ...), so the result is what a UwColorEnhancer gives.
 * The base appends the per-buffer timing (uw_buffer_add_timing); metas stay on the
 * buffer (in place) and are copied when a new buffer is made.
 */
#pragma once

#include <string>

#include <gst/video/gstvideofilter.h>
#include <gst/video/video.h>
#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"
#include "uwenhancer.h"

G_BEGIN_DECLS

#define UW_TYPE_Y_ENHANCER (uw_y_enhancer_get_type())
G_DECLARE_DERIVABLE_TYPE(UwYEnhancer, uw_y_enhancer, UW, Y_ENHANCER, GstVideoFilter)

struct _UwYEnhancerClass {
  GstVideoFilterClass parent_class;

  gboolean (*snapshot)(UwYEnhancer *self);
  gboolean (*process)(UwYEnhancer *self, cv::Mat &y, std::string *error);
  /* Optional: FALSE, with *error naming the setting, when the current settings cannot
   * work (width x height: the negotiated frame size, 0 x 0 at start). Object lock held.
   * Called at start and at caps, so bad settings fail the state change (RESOURCE/SETTINGS)
   * instead of the first frame. */
  gboolean (*check)(UwYEnhancer *self, int width, int height, std::string *error);
  gboolean (*needs_color)(UwYEnhancer *self);
  gboolean (*process_color)(UwYEnhancer *self, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                            std::string *error);
};

G_END_DECLS
