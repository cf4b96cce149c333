/* The uwar plugin: every element of the project. */
#define PACKAGE "uwar"
#include <gst/gst.h>

#include <opencv2/core.hpp>

#include "plugin.h"

/* OPENCV_FOR_THREADS_NUM=N: OpenCV's parallel loops on N threads (1: on the calling element's
 * own thread). Debian's OpenCV 4.6 runs them on TBB, which ignores that variable, so the plugin
 * applies it when it is loaded: with UWAR_TIMING_CLOCK=thread-cpu the timing meta then counts all
 * of an element's OpenCV work (docs/metadata.md). Unset or not a number >= 0: OpenCV's default. */
static void apply_opencv_threads() {
  const gchar *text = g_getenv("OPENCV_FOR_THREADS_NUM");
  if (!text || !*text) return;
  gchar *end = nullptr;
  const gint64 n = g_ascii_strtoll(text, &end, 10);
  if (*end != '\0' || n < 0 || n > 1024) {
    g_warning("uwar: ignoring OPENCV_FOR_THREADS_NUM=%s (not a number of threads)", text);
    return;
  }
  cv::setNumThreads(static_cast<int>(n));
}

static gboolean plugin_init(GstPlugin *plugin) {
  gboolean ok = TRUE;
  apply_opencv_threads();
  /* enhancers */
  ok &= GST_ELEMENT_REGISTER(uwgaussian, plugin);
  ok &= GST_ELEMENT_REGISTER(uwmedian, plugin);
  ok &= GST_ELEMENT_REGISTER(uwbilateral, plugin);
  ok &= GST_ELEMENT_REGISTER(uwhisteq, plugin);
  ok &= GST_ELEMENT_REGISTER(uwclahe, plugin);
  ok &= GST_ELEMENT_REGISTER(uwdeblur, plugin);
  ok &= GST_ELEMENT_REGISTER(uwwb, plugin);
  ok &= GST_ELEMENT_REGISTER(uwmbwb, plugin);
  ok &= GST_ELEMENT_REGISTER(uwfusion, plugin);
  ok &= GST_ELEMENT_REGISTER(uwbcp, plugin);
  ok &= GST_ELEMENT_REGISTER(uwauto, plugin);
  /* detectors */
  ok &= GST_ELEMENT_REGISTER(arucodetect, plugin);
  ok &= GST_ELEMENT_REGISTER(aruco3detect, plugin);
  ok &= GST_ELEMENT_REGISTER(uwaruco, plugin);
  ok &= GST_ELEMENT_REGISTER(apriltagdetect, plugin);
  /* tracking */
  ok &= GST_ELEMENT_REGISTER(uwtrack, plugin);
  /* scoring */
  ok &= GST_ELEMENT_REGISTER(uwcountsink, plugin);
  /* pose and augmented reality */
  ok &= GST_ELEMENT_REGISTER(uwpose, plugin);
  ok &= GST_ELEMENT_REGISTER(uwoverlay, plugin);
  /* sources */
  ok &= GST_ELEMENT_REGISTER(uwscenesrc, plugin);
  return ok;
}

GST_PLUGIN_DEFINE(GST_VERSION_MAJOR, GST_VERSION_MINOR, uwar,
    "Marker-based augmented reality under water: enhancers, detectors, pose, overlay, scoring",
    plugin_init, "0.1.0", "LGPL", "uwar", "uwar")
