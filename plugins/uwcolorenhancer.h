/* UwColorEnhancer: the base class of the colour enhancers (uwwb, uwmbwb, uwfusion, uwbcp).
 *
 * Caps: every format the detectors take. The packed RGB formats (UW_PACKED_RGB_FORMATS)
 * are worked on in place; the YUV formats (I420, YV12, NV12, NV21, Y42B, Y444) are
 * converted into a packed RGB scratch frame and back, so "decodebin ! uwwb ! arucodetect"
 * needs no videoconvert: 4:2:0 at even sizes with OpenCV's SIMD cvtColor
 * (uwar::imgproc::Yuv420Rgb, in place on the frame when its planes are laid out as
 * OpenCV's I420), 4:2:2, 4:4:4 and odd-sized 4:2:0 with GstVideoConverter (one thread);
 * both read the Y'CbCr as BT.601 limited range, whatever the caps' colorimetry. GRAY8 is
 * processed as RGB with R = G = B and its luma written back. Same caps in and
 * out, in place: metas on the buffer (marker truth, timing, ...) stay on it.
 *
 * A subclass supplies:
 *   - process(): enhance the packed 8-bit image (3 or 4 channels) in place; `layout`
 *     says where R, G and B sit (uwar::imgproc::PackedLayout from uwar/gray.hpp). Streaming
 *     thread, no lock held. Return FALSE and set *error to fail the stream with it.
 *   - snapshot() (optional): called once per frame with the object lock held, after the
 *     controller synced the properties: copy the settings process() will use. Return
 *     TRUE when they are an identity; the element then goes passthrough.
 *   - check() (optional): refuse impossible settings at start and at caps.
 *   - reset() (optional): forget frame-to-frame state; called at start, flush-stop and
 *     stream-start.
 * The base appends the per-buffer timing (uw_buffer_add_timing) and keeps the caps.
 * Subclasses may override src_event/sink_event (chain up to the parent class).
 * Properties should be GST_PARAM_CONTROLLABLE; the base calls gst_object_sync_values.
 */
#pragma once

#include <string>

#include <gst/video/gstvideofilter.h>
#include <gst/video/video.h>
#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"

G_BEGIN_DECLS

#define UW_TYPE_COLOR_ENHANCER (uw_color_enhancer_get_type())
G_DECLARE_DERIVABLE_TYPE(UwColorEnhancer, uw_color_enhancer, UW, COLOR_ENHANCER, GstVideoFilter)

struct _UwColorEnhancerClass {
  GstVideoFilterClass parent_class;

  gboolean (*snapshot)(UwColorEnhancer *self);
  gboolean (*process)(UwColorEnhancer *self, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                      std::string *error);
  void (*reset)(UwColorEnhancer *self);
  /* Optional: FALSE, with *error naming the setting, when the current settings cannot
   * work (width x height: the negotiated frame size, 0 x 0 at start). Object lock held.
   * Called at start and at caps: bad settings fail the state change (RESOURCE/SETTINGS). */
  gboolean (*check)(UwColorEnhancer *self, int width, int height, std::string *error);
};

/* The negotiated input format (e.g. to tell I420 input apart in a subclass). */
GstVideoFormat uw_color_enhancer_get_format(UwColorEnhancer *self);

G_END_DECLS
