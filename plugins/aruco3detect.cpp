/* aruco3detect: OpenCV's ARUco3 fast mode (Romero-Ramirez et al. 2018): the image is
 * downscaled so that the smallest marker looked for becomes min-side-length-canonical
 * pixels wide, contours are found there and refined back in the full image.
 * Algorithm: uwar::detect::ArucoDetector with uwar::detect::aruco3_parameters (lib/core). */
#include "arucodetect.h"

#include "uwar/detect/aruco_detector.hpp"
#include "uwsettings.h"

namespace {
struct Settings {
  /* Markers shorter than this fraction of the longer image side are not looked for:
   * 0.05 at 1080p is 96 pixels, shrunk to 32 (a third of the image's side). */
  double min_marker_length_ratio = 0.05;
  int min_side_length_canonical = 32;
};

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>{
      uw::number("min-marker-length-ratio", "Min marker length ratio",
          "Shortest marker side looked for, as a fraction of the longer image side; the image is "
          "downscaled accordingly (0: no downscaling, no speed-up, and OpenCV forces sub-pixel "
          "refinement)", &Settings::min_marker_length_ratio, 0.0, 1.0, rw),
      uw::number("min-side-length-canonical", "Min side length canonical",
          "Side in pixels that the shortest marker looked for has in the downscaled image",
          &Settings::min_side_length_canonical, 8, 1024, rw),
  };
  return t;
}

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
};
}  // namespace

struct _UwAruco3Detect {
  UwArucoDetect parent;
  Private *p;
};

#define UW_TYPE_ARUCO3_DETECT (uw_aruco3_detect_get_type())
G_DECLARE_FINAL_TYPE(UwAruco3Detect, uw_aruco3_detect, UW, ARUCO3_DETECT, UwArucoDetect)
G_DEFINE_TYPE(UwAruco3Detect, uw_aruco3_detect, UW_TYPE_ARUCO_DETECT);

static void uw_aruco3_detect_init(UwAruco3Detect *self) { self->p = new Private(); }

static void uw_aruco3_detect_finalize(GObject *object) {
  delete UW_ARUCO3_DETECT(object)->p;
  G_OBJECT_CLASS(uw_aruco3_detect_parent_class)->finalize(object);
}

/* Object lock held (arucodetect's create_detector). */
static void uw_aruco3_detect_adjust(UwArucoDetect *base, cv::aruco::DetectorParameters *p) {
  const Settings &s = UW_ARUCO3_DETECT(base)->p->settings.value;
  p->useAruco3Detection = true;
  p->minMarkerLengthRatioOriginalImg = (float) s.min_marker_length_ratio;
  p->minSideLengthCanonicalImg = s.min_side_length_canonical;
}

static void uw_aruco3_detect_class_init(UwAruco3DetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_aruco3_detect_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_ARUCO3_DETECT(o)->p->settings; },
              uw_detector_subclass_settings_changed);
  UW_ARUCO_DETECT_CLASS(klass)->adjust_parameters = uw_aruco3_detect_adjust;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "ARUco3 marker detector",
      "Filter/Analyzer/Video",
      "Detects square fiducial markers with OpenCV's fast ARUco3 mode (downscaled contour search)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(aruco3detect, "aruco3detect", GST_RANK_NONE, UW_TYPE_ARUCO3_DETECT);
