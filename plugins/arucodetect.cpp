/* arucodetect: OpenCV's classic ArUco detector (cv::aruco::detectMarkers), with its
 * main DetectorParameters as properties. Algorithm: uwar::detect::ArucoDetector (lib/core). */
#include "arucodetect.h"

#include <variant>

#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwcommon.h"

using Params = cv::aruco::DetectorParameters;

namespace {

/* The DetectorParameters fields that have a property here, from uwar's one table (which
 * also checks params-file values); the defaults are OpenCV's own. */
const std::vector<const uwar::detect::ArucoParameter *> &properties() {
  static const auto &p = *new std::vector<const uwar::detect::ArucoParameter *>([] {
    std::vector<const uwar::detect::ArucoParameter *> v;
    for (const uwar::detect::ArucoParameter &a : uwar::detect::aruco_parameters())
      if (a.property) v.push_back(&a);
    return v;
  }());
  return p;
}

enum { PROP_0, PROP_CORNER_REFINEMENT, PROP_PARAMS_FILE, PROP_FIRST_PARAM };

struct Settings {
  Params params;  /* OpenCV's defaults */
  std::string params_file;
};

}  // namespace

typedef struct {
  Settings *settings;  /* under the object lock */
} UwArucoDetectPrivate;

G_DEFINE_TYPE_WITH_PRIVATE(UwArucoDetect, uw_aruco_detect, UW_TYPE_DETECTOR);

static Settings &settings_of(UwArucoDetect *self) {
  return *static_cast<UwArucoDetectPrivate *>(uw_aruco_detect_get_instance_private(self))->settings;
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

static void uw_aruco_detect_init(UwArucoDetect *self) {
  static_cast<UwArucoDetectPrivate *>(uw_aruco_detect_get_instance_private(self))->settings = new Settings();
}

static void uw_aruco_detect_finalize(GObject *object) {
  delete &settings_of(UW_ARUCO_DETECT(object));
  G_OBJECT_CLASS(uw_aruco_detect_parent_class)->finalize(object);
}

static void uw_aruco_detect_set_property(GObject *object, guint prop_id, const GValue *value,
                                         GParamSpec *pspec) {
  UwArucoDetect *self = UW_ARUCO_DETECT(object);
  Settings &s = settings_of(self);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_CORNER_REFINEMENT) {
    s.params.cornerRefinementMethod = g_value_get_enum(value);
  } else if (prop_id == PROP_PARAMS_FILE) {
    const gchar *v = g_value_get_string(value);
    s.params_file = v ? v : "";
  } else if (prop_id >= PROP_FIRST_PARAM && prop_id < PROP_FIRST_PARAM + properties().size()) {
    const uwar::detect::ArucoParameter &ps = *properties()[prop_id - PROP_FIRST_PARAM];
    std::visit([&](auto field) {
      using T = std::remove_cv_t<std::remove_reference_t<decltype(s.params.*field)>>;
      if constexpr (std::is_same_v<T, int>) s.params.*field = g_value_get_int(value);
      else if constexpr (std::is_same_v<T, double>) s.params.*field = g_value_get_double(value);
      else if constexpr (std::is_same_v<T, float>) s.params.*field = (float) g_value_get_double(value);
      else s.params.*field = g_value_get_boolean(value);
    }, ps.field);
  } else {
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  }
  GST_OBJECT_UNLOCK(self);
  uw_detector_settings_changed(UW_DETECTOR(self));
}

static void uw_aruco_detect_get_property(GObject *object, guint prop_id, GValue *value,
                                         GParamSpec *pspec) {
  UwArucoDetect *self = UW_ARUCO_DETECT(object);
  Settings &s = settings_of(self);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_CORNER_REFINEMENT) {
    g_value_set_enum(value, s.params.cornerRefinementMethod);
  } else if (prop_id == PROP_PARAMS_FILE) {
    g_value_set_string(value, s.params_file.c_str());
  } else if (prop_id >= PROP_FIRST_PARAM && prop_id < PROP_FIRST_PARAM + properties().size()) {
    const uwar::detect::ArucoParameter &ps = *properties()[prop_id - PROP_FIRST_PARAM];
    std::visit([&](auto field) {
      using T = std::remove_cv_t<std::remove_reference_t<decltype(s.params.*field)>>;
      if constexpr (std::is_same_v<T, int>) g_value_set_int(value, s.params.*field);
      else if constexpr (std::is_same_v<T, double>) g_value_set_double(value, s.params.*field);
      else if constexpr (std::is_same_v<T, float>) g_value_set_double(value, s.params.*field);
      else g_value_set_boolean(value, s.params.*field);
    }, ps.field);
  } else {
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  }
  GST_OBJECT_UNLOCK(self);
}

static uwar::detect::MarkerDetector *uw_aruco_detect_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwArucoDetect *self = UW_ARUCO_DETECT(base);
  UwArucoDetectClass *klass = UW_ARUCO_DETECT_GET_CLASS(self);
  GST_OBJECT_LOCK(self);
  Settings s = settings_of(self);
  if (klass->adjust_parameters) klass->adjust_parameters(self, &s.params);
  GST_OBJECT_UNLOCK(self);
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
  gobject_class->set_property = uw_aruco_detect_set_property;
  gobject_class->get_property = uw_aruco_detect_get_property;
  gobject_class->finalize = uw_aruco_detect_finalize;
  UW_DETECTOR_CLASS(klass)->create_detector = uw_aruco_detect_create_detector;
  UW_DETECTOR_CLASS(klass)->check_frame_size = uw_aruco_detect_check_frame_size;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING);
  const Params defaults;
  g_object_class_install_property(gobject_class, PROP_CORNER_REFINEMENT,
      g_param_spec_enum("corner-refinement", "Corner refinement", "Corner refinement method",
          corner_refinement_get_type(), defaults.cornerRefinementMethod, rw));
  g_object_class_install_property(gobject_class, PROP_PARAMS_FILE,
      g_param_spec_string("params-file", "Parameters file",
          "OpenCV detector parameters file (YAML/XML/JSON like OpenCV's detector_params.yml), read "
          "over the property values when the element starts; values are checked against the "
          "properties' ranges", "", rw));
  for (guint i = 0; i < properties().size(); i++) {
    const uwar::detect::ArucoParameter &ps = *properties()[i];
    GParamSpec *spec = std::visit([&](auto field) -> GParamSpec * {
      /* defaults is const: the member's type is `const T`, strip it before comparing. */
      using T = std::remove_cv_t<std::remove_reference_t<decltype(defaults.*field)>>;
      if constexpr (std::is_same_v<T, int>)
        return g_param_spec_int(ps.property, ps.property, ps.blurb, (int) ps.min, (int) ps.max, defaults.*field, rw);
      else if constexpr (std::is_same_v<T, bool>)
        return g_param_spec_boolean(ps.property, ps.property, ps.blurb, defaults.*field, rw);
      else
        return g_param_spec_double(ps.property, ps.property, ps.blurb, ps.min, ps.max, defaults.*field, rw);
    }, ps.field);
    g_object_class_install_property(gobject_class, PROP_FIRST_PARAM + i, spec);
  }

  if (G_TYPE_FROM_CLASS(klass) == UW_TYPE_ARUCO_DETECT)
    gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "ArUco marker detector",
        "Filter/Analyzer/Video", "Detects square fiducial markers with OpenCV's classic ArUco detector",
        "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(arucodetect, "arucodetect", GST_RANK_NONE, UW_TYPE_ARUCO_DETECT);
