/* aruco3detect: OpenCV's ARUco3 fast mode (Romero-Ramirez et al. 2018): the image is
 * downscaled so that the smallest marker looked for becomes min-side-length-canonical
 * pixels wide, contours are found there and refined back in the full image.
 * Algorithm: uwar::detect::ArucoDetector with uwar::detect::aruco3_parameters (lib/core). */
#include "arucodetect.h"

#include "uwar/detect/aruco_detector.hpp"

/* Markers shorter than this fraction of the longer image side are not looked for:
 * 0.05 at 1080p is 96 pixels, shrunk to 32 (a third of the image's side). */
#define DEFAULT_MIN_MARKER_LENGTH_RATIO 0.05
#define DEFAULT_MIN_SIDE_LENGTH_CANONICAL 32

enum { PROP_0, PROP_MIN_MARKER_LENGTH_RATIO = 1000, PROP_MIN_SIDE_LENGTH_CANONICAL };

struct _UwAruco3Detect {
  UwArucoDetect parent;
  gdouble min_marker_length_ratio;  /* under the object lock */
  gint min_side_length_canonical;
};

#define UW_TYPE_ARUCO3_DETECT (uw_aruco3_detect_get_type())
G_DECLARE_FINAL_TYPE(UwAruco3Detect, uw_aruco3_detect, UW, ARUCO3_DETECT, UwArucoDetect)
G_DEFINE_TYPE(UwAruco3Detect, uw_aruco3_detect, UW_TYPE_ARUCO_DETECT);

static void uw_aruco3_detect_init(UwAruco3Detect *self) {
  self->min_marker_length_ratio = DEFAULT_MIN_MARKER_LENGTH_RATIO;
  self->min_side_length_canonical = DEFAULT_MIN_SIDE_LENGTH_CANONICAL;
}

static void uw_aruco3_detect_set_property(GObject *object, guint prop_id, const GValue *value,
                                          GParamSpec *pspec) {
  UwAruco3Detect *self = UW_ARUCO3_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_MIN_MARKER_LENGTH_RATIO: self->min_marker_length_ratio = g_value_get_double(value); break;
    case PROP_MIN_SIDE_LENGTH_CANONICAL: self->min_side_length_canonical = g_value_get_int(value); break;
    default:
      GST_OBJECT_UNLOCK(self);
      /* Everything else belongs to arucodetect. */
      G_OBJECT_CLASS(uw_aruco3_detect_parent_class)->set_property(object, prop_id, value, pspec);
      return;
  }
  GST_OBJECT_UNLOCK(self);
  uw_detector_settings_changed(UW_DETECTOR(self));
}

static void uw_aruco3_detect_get_property(GObject *object, guint prop_id, GValue *value,
                                          GParamSpec *pspec) {
  UwAruco3Detect *self = UW_ARUCO3_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_MIN_MARKER_LENGTH_RATIO: g_value_set_double(value, self->min_marker_length_ratio); break;
    case PROP_MIN_SIDE_LENGTH_CANONICAL: g_value_set_int(value, self->min_side_length_canonical); break;
    default:
      GST_OBJECT_UNLOCK(self);
      G_OBJECT_CLASS(uw_aruco3_detect_parent_class)->get_property(object, prop_id, value, pspec);
      return;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_aruco3_detect_adjust(UwArucoDetect *base, cv::aruco::DetectorParameters *p) {
  UwAruco3Detect *self = UW_ARUCO3_DETECT(base);
  p->useAruco3Detection = true;
  p->minMarkerLengthRatioOriginalImg = (float) self->min_marker_length_ratio;
  p->minSideLengthCanonicalImg = self->min_side_length_canonical;
}

static void uw_aruco3_detect_class_init(UwAruco3DetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_aruco3_detect_set_property;
  gobject_class->get_property = uw_aruco3_detect_get_property;
  UW_ARUCO_DETECT_CLASS(klass)->adjust_parameters = uw_aruco3_detect_adjust;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING);
  g_object_class_install_property(gobject_class, PROP_MIN_MARKER_LENGTH_RATIO,
      g_param_spec_double("min-marker-length-ratio", "Min marker length ratio",
          "Shortest marker side looked for, as a fraction of the longer image side; the image is "
          "downscaled accordingly (0: no downscaling, no speed-up, and OpenCV forces sub-pixel "
          "refinement)", 0.0, 1.0, DEFAULT_MIN_MARKER_LENGTH_RATIO, rw));
  g_object_class_install_property(gobject_class, PROP_MIN_SIDE_LENGTH_CANONICAL,
      g_param_spec_int("min-side-length-canonical", "Min side length canonical",
          "Side in pixels that the shortest marker looked for has in the downscaled image",
          8, 1024, DEFAULT_MIN_SIDE_LENGTH_CANONICAL, rw));

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "ARUco3 marker detector",
      "Filter/Analyzer/Video",
      "Detects square fiducial markers with OpenCV's fast ARUco3 mode (downscaled contour search)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(aruco3detect, "aruco3detect", GST_RANK_NONE, UW_TYPE_ARUCO3_DETECT);
