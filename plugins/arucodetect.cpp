/* arucodetect: OpenCV's classic ArUco detector (cv::aruco::detectMarkers), with its
 * main DetectorParameters as properties. Algorithm: uwar::detect::ArucoDetector (lib/core). */
#include "arucodetect.h"

#include <type_traits>
#include <utility>
#include <variant>

#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwcommon.h"
#include "uwsettings.h"

using Params = cv::aruco::DetectorParameters;

namespace {

/* Off: arucodetect and aruco3detect are OpenCV's detectors as the chapter ran them. */
#define DEFAULT_RETRY_REJECTED false

struct Settings {
  Params params;  /* OpenCV's defaults */
  std::string params_file;
  bool retry_rejected = DEFAULT_RETRY_REJECTED;
};

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
};

}  // namespace

typedef struct {
  Private *p;
} UwArucoDetectPrivate;

G_DEFINE_TYPE_WITH_PRIVATE(UwArucoDetect, uw_aruco_detect, UW_TYPE_DETECTOR);

static Private *priv_of(UwArucoDetect *self) {
  return static_cast<UwArucoDetectPrivate *>(uw_aruco_detect_get_instance_private(self))->p;
}

static GType corner_refinement_get_type() {
  static GType type = 0;
  static const GEnumValue values[] = {
      {cv::aruco::CORNER_REFINE_NONE, "No refinement (contour pixels)", "none"},
      {cv::aruco::CORNER_REFINE_SUBPIX, "Sub-pixel corner refinement (cornerSubPix)", "subpix"},
      {cv::aruco::CORNER_REFINE_CONTOUR, "Line fitting on the contour", "contour"},
      {cv::aruco::CORNER_REFINE_APRILTAG, "AprilTag's edge refinement", "apriltag"},
      {0, NULL, NULL}};
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static("UwArucoCornerRefinement", values));
  return type;
}

/* corner-refinement, params-file, then the DetectorParameters fields that have a property,
 * from uwar's one table (which also checks params-file values); the defaults are OpenCV's. */
static const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>([&] {
    std::vector<uw::Row> rows{
        uw::enumeration("corner-refinement", "Corner refinement", "Corner refinement method", &Settings::params,
                        &Params::cornerRefinementMethod, corner_refinement_get_type, rw),
        uw::string("params-file", "Parameters file",
                   "OpenCV detector parameters file (YAML/XML/JSON like OpenCV's detector_params.yml), read "
                   "over the property values when the element starts; values are checked against the "
                   "properties' ranges", &Settings::params_file, rw)};
    for (const uwar::detect::ArucoParameter &a : uwar::detect::aruco_parameters()) {
      if (!a.property) continue;
      rows.push_back(std::visit([&](auto field) {
        /* (of a const Params, .*field would be `const T`: strip it before comparing) */
        using T = std::remove_cv_t<std::remove_reference_t<decltype(std::declval<const Params &>().*field)>>;
        if constexpr (std::is_same_v<T, bool>)
          return uw::boolean(a.property, a.property, a.blurb, &Settings::params, field, rw);
        else
          return uw::number(a.property, a.property, a.blurb, &Settings::params, field, a.min, a.max, rw);
      }, a.field));
    }
    rows.push_back(uw_detector_retry_rejected_row(&Settings::retry_rejected));
    return uw::Table<Settings>(std::move(rows));
  }());
  return t;
}

static void uw_aruco_detect_init(UwArucoDetect *self) {
  static_cast<UwArucoDetectPrivate *>(uw_aruco_detect_get_instance_private(self))->p = new Private();
}

static void uw_aruco_detect_finalize(GObject *object) {
  delete priv_of(UW_ARUCO_DETECT(object));
  G_OBJECT_CLASS(uw_aruco_detect_parent_class)->finalize(object);
}

static uwar::detect::MarkerDetector *uw_aruco_detect_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwArucoDetect *self = UW_ARUCO_DETECT(base);
  UwArucoDetectClass *klass = UW_ARUCO_DETECT_GET_CLASS(self);
  Settings s;
  GST_OBJECT_LOCK(self);
  priv_of(self)->settings.copy_locked(s);
  if (klass->adjust_parameters) klass->adjust_parameters(self, &s.params);
  GST_OBJECT_UNLOCK(self);
  uw_detector_set_retry_rejected(base, s.retry_rejected);
  try {
    auto dict = uwar::detect::resolve_aruco_dictionary(common.dictionary, common.dictionary_file, family);
    if (!s.params_file.empty() && !uw_check_input_file(GST_ELEMENT(self), "params-file", s.params_file))
      return nullptr;  /* posted */
    if (!s.params_file.empty()) {
      const auto ignored = uwar::detect::load_detector_parameters(s.params_file, s.params);
      std::string keys;
      for (const auto &k : ignored) keys += (keys.empty() ? "" : ", ") + k;
      if (!keys.empty())
        GST_ELEMENT_WARNING(self, RESOURCE, SETTINGS, ("params-file '%s': ignored keys that are not detector "
            "parameters: %s", s.params_file.c_str(), keys.c_str()), (NULL));
    }
    if (s.params.adaptiveThreshWinSizeMin > s.params.adaptiveThreshWinSizeMax) {
      *error = "adaptive-thresh-win-size-min (" + std::to_string(s.params.adaptiveThreshWinSizeMin) +
               ") is larger than adaptive-thresh-win-size-max (" +
               std::to_string(s.params.adaptiveThreshWinSizeMax) + ")";
      return nullptr;
    }
    return new uwar::detect::ArucoDetector(dict, s.params);
  } catch (const uwar::Error &e) {
    *error = e.what();
    return nullptr;
  }
}

/* ARUco3 (also when a params-file switches it on) runs only where its pyramid fits. */
static gboolean uw_aruco_detect_check_frame_size(UwDetector *, uwar::detect::MarkerDetector *algorithm,
                                                 int width, int height, std::string *error) {
  const auto *d = dynamic_cast<uwar::detect::ArucoDetector *>(algorithm);
  if (!d) return TRUE;
  *error = uwar::detect::aruco3_frame_problem(d->parameters(), width, height);
  return error->empty();
}

static void uw_aruco_detect_class_init(UwArucoDetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_aruco_detect_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &priv_of(UW_ARUCO_DETECT(o))->settings; },
              uw_detector_subclass_settings_changed);
  UW_DETECTOR_CLASS(klass)->create_detector = uw_aruco_detect_create_detector;
  UW_DETECTOR_CLASS(klass)->check_frame_size = uw_aruco_detect_check_frame_size;

  if (G_TYPE_FROM_CLASS(klass) == UW_TYPE_ARUCO_DETECT)
    gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "ArUco marker detector",
        "Filter/Analyzer/Video", "Detects square fiducial markers with OpenCV's classic ArUco detector",
        "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(arucodetect, "arucodetect", GST_RANK_NONE, UW_TYPE_ARUCO_DETECT);
