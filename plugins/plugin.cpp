/* The uwar plugin: every element of the project. */
#define PACKAGE "uwar"
#include <gst/gst.h>

#include "plugin.h"

static gboolean plugin_init(GstPlugin *plugin) {
  gboolean ok = TRUE;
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
  /* detectors */
  ok &= GST_ELEMENT_REGISTER(arucodetect, plugin);
  ok &= GST_ELEMENT_REGISTER(aruco3detect, plugin);
  ok &= GST_ELEMENT_REGISTER(uwaruco, plugin);
  ok &= GST_ELEMENT_REGISTER(apriltagdetect, plugin);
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
