/* Small helpers shared by every uwar element. */
#pragma once

#include <chrono>
#include <cstdint>
#include <ctime>
#include <string>
#include <vector>

#include <gst/gst.h>
#include <gst/video/video.h>
#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"

/* Formats whose first plane is the luma (or grey) image, and the packed RGB formats. */
#define UW_LUMA_FORMATS "GRAY8, I420, YV12, NV12, NV21, Y42B, Y444"
#define UW_PACKED_RGB_FORMATS "BGR, RGB, BGRx, RGBx, xRGB, xBGR, BGRA, RGBA"

/* Microseconds for the per-element timing meta: monotonic wall-clock time, or, with
 * UWAR_TIMING_CLOCK=thread-cpu in the environment, the calling thread's CPU time (what the
 * element itself spent, whatever else the machine runs; the scorer's Table 5 uses it). */
static inline guint64 uw_now_us() {
  static const bool thread_cpu = [] {
    const char *c = g_getenv("UWAR_TIMING_CLOCK");
    return c && g_str_equal(c, "thread-cpu");
  }();
  if (thread_cpu) {
    struct timespec ts;
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0)
      return (guint64) ts.tv_sec * 1000000u + (guint64) ts.tv_nsec / 1000u;
  }
  return (guint64) std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch()).count();
}

/* TRUE for formats whose plane 0 is 8-bit luma/grey. */
gboolean uw_format_has_luma_plane(GstVideoFormat format);
/* The R, G, B byte offsets of a packed 3- or 4-byte RGB format; FALSE for others. */
gboolean uw_packed_layout(const GstVideoInfo *info, uwar::imgproc::PackedLayout *layout);
/* A cv::Mat view of plane @plane of a mapped frame, stride honoured, no copy. */
cv::Mat uw_plane_view(GstVideoFrame *frame, guint plane);
/* Adds ALWAYS "sink" and "src" pad templates of raw video in @formats (any size and rate). */
void uw_add_video_pad_templates(GstElementClass *klass, const char *formats);
/* TRUE for uwar's own metas (markers, timing), which every uwar element carries over. */
gboolean uw_is_uwar_meta(const GstMeta *meta);
/* Gives the grey image of a mapped frame: a view of the luma plane when there is one,
 * otherwise the BT.601 luma converted into @scratch (reused across frames). */
cv::Mat uw_gray_of(GstVideoFrame *frame, cv::Mat &scratch);
/* Makes the default instance name of @klass's elements (and its subclasses') the factory
 * name + N ("uwaruco0", "arucodetect0"), as every GStreamer element has, instead of
 * GstObject's lower-cased type name ("uwuwaruco0"). A name given at construction wins. */
void uw_element_class_name_by_factory(GObjectClass *klass);

/* Checks, before a loader reads it, that the file @path named by @property exists and can be
 * opened for reading. Posts RESOURCE/NOT_FOUND (no such file) or RESOURCE/OPEN_READ
 * (permission, a directory, a FIFO or device, ...) naming the property and the file, and returns FALSE;
 * TRUE when it can be read. Content errors are the loader's (RESOURCE/SETTINGS), see
 * docs/errors.md. */
gboolean uw_check_input_file(GstElement *element, const char *property, const std::string &path);

/* The end of an element's check of its settings (@width 0: at start, else for caps of that
 * width): when !@ok, posts RESOURCE/SETTINGS with @problem (docs/errors.md). Returns @ok.
 * For caps, a problem is posted once until the element starts again or takes caps that work
 * (upstream offers the same caps several times). */
gboolean uw_settings_checked(GstElement *element, gboolean ok, const std::string &problem, int width);
/* Forgets the caps problem uw_settings_checked posted last (at start). */
void uw_settings_refusal_forget(GstElement *element);

/* The nick of @value in the enum @type ("" when it has none), and the value of @nick (or
 * @fallback): for elements that keep a closed choice as its name. */
const char *uw_enum_nick(GType type, int value);
int uw_enum_value(GType type, const std::string &nick, int fallback);
/* A GstValueArray property of doubles (`<0.0, 0.1, 0.0>` in gst-launch) read into a
 * std::vector and written from one. */
std::vector<double> uw_value_array_doubles(const GValue *value);
void uw_value_array_set_doubles(GValue *value, const std::vector<double> &v);
