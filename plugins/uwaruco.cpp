/* uwaruco: UWARUco, ArUco adapted to underwater images (Čejka et al., Remote Sensing
 * 11(4):459, 2019): masked multi-window thresholding whose mask follows the markers of the
 * previous frame. Algorithm: uwar::detect::UwArucoDetector (lib/core); docs/uwaruco.md. */
#include "uwdetector.h"

#include "uwar/detect/detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/error.hpp"
#include "uwsettings.h"

namespace {
using Params = uwar::detect::UwArucoParams;
/* The library's parameters (its defaults), with the three threshold windows as properties
 * of their own (0 = the pass is off). */
struct Settings {
  int window_small = Params().threshold_windows[0], window_medium = Params().threshold_windows[1],
      window_large = Params().threshold_windows[2];
  Params params;
  /* On: uwaruco is uwar's own underwater detector, and the retry costs nothing measurable
   * (docs/uwaruco.md). */
  bool retry_rejected = true;
};

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>{
      uw::number("window-small", "window-small",
          "Window of the first adaptive-threshold pass at 1080p (scaled with the longer image side, "
          "odd, at least 3); 0 switches the pass off", &Settings::window_small, 0, 1001, rw),
      uw::number("window-medium", "window-medium",
          "Window of the second adaptive-threshold pass at 1080p; 0 switches the pass off", &Settings::window_medium,
          0, 1001, rw),
      uw::number("window-large", "window-large",
          "Window of the third adaptive-threshold pass at 1080p; 0 switches the pass off", &Settings::window_large, 0,
          1001, rw),
      uw::number("threshold-constant", "Threshold constant",
          "Grey levels below the window's mean a pixel must be to count as dark", &Settings::params,
          &Params::threshold_constant, -255, 255, rw),
      uw::boolean("dark-threshold", "Dark threshold",
          "In dark water the threshold constant shrinks with the window's mean above the frame's black level "
          "(min(threshold-constant, 1 + (mean - black) / 4)): outlines of 7-8 grey levels close; "
          "more markers found and more of them with corners off (docs/uwaruco.md)", &Settings::params,
          &Params::dark_threshold, rw),
      uw::number("block-size", "Block size",
          "Side of the mask's min/max blocks at 1080p (pixels, scaled with the image)", &Settings::params,
          &Params::block_size, 2, 256, rw),
      uw::number("mask-radius", "Mask radius",
          "Neighbouring blocks on each side over which block minima are eroded and maxima dilated",
          &Settings::params, &Params::mask_radius, 0, 16, rw),
      uw::boolean("feedback", "Feedback",
          "Set the mask's thresholds from the markers of the previous frame (no marker: no mask); "
          "when off, brightness-threshold and noise-threshold are used", &Settings::params, &Params::feedback, rw),
      uw::number("brightness-factor", "Brightness factor",
          "Feedback: brightness threshold = this x the dimmest previous marker's brightest pixel",
          &Settings::params, &Params::brightness_factor, 0, 1, rw),
      uw::number("noise-factor", "Noise factor",
          "Feedback: noise threshold = this x the lowest previous marker contrast (max - min)",
          &Settings::params, &Params::noise_factor, 0, 1, rw),
      uw::number("brightness-threshold", "Brightness threshold",
          "Without feedback: blocks whose neighbourhood maximum is below this are masked off "
          "(0 with noise-threshold 0: no mask)", &Settings::params, &Params::fixed_brightness_threshold, 0, 255, rw),
      uw::number("noise-threshold", "Noise threshold",
          "Without feedback: blocks whose neighbourhood max - min is below this are masked off",
          &Settings::params, &Params::fixed_noise_threshold, 0, 255, rw),
      uw::number("min-marker-perimeter-rate", "Min marker perimeter rate",
          "Smallest marker perimeter, relative to the longer image side", &Settings::params,
          &Params::min_marker_perimeter_rate, 0.001, 4.0, rw),
      uw::boolean("subpix", "Sub-pixel corners", "Refine the corners with cv::cornerSubPix", &Settings::params,
          &Params::subpix, rw),
      uw::number("subpix-window-rate", "Sub-pixel window rate",
          "Half-window of the corner refinement as a fraction of the marker's cell side "
          "(at least 2 pixels)", &Settings::params, &Params::subpix_window_rate, 0.05, 2.0, rw),
      uw::number("max-search-side", "Max search side",
          "Frames whose longer side exceeds this are searched for contours in a copy shrunk to it "
          "(area average; bits and corners are read in the full frame); windows and blocks scale "
          "with it; 0 never shrinks", &Settings::params, &Params::max_search_side, 0, 65536, rw),
      uw_detector_retry_rejected_row(&Settings::retry_rejected),
  };
  return t;
}

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
};
}  // namespace

struct _UwUwAruco {
  UwDetector parent;
  Private *p;
};

#define UW_TYPE_UWARUCO (uw_uwaruco_get_type())
G_DECLARE_FINAL_TYPE(UwUwAruco, uw_uwaruco, UW, UWARUCO, UwDetector)
G_DEFINE_TYPE(UwUwAruco, uw_uwaruco, UW_TYPE_DETECTOR);

static void uw_uwaruco_init(UwUwAruco *self) { self->p = new Private(); }

static void uw_uwaruco_finalize(GObject *object) {
  delete UW_UWARUCO(object)->p;
  G_OBJECT_CLASS(uw_uwaruco_parent_class)->finalize(object);
}

static uwar::detect::MarkerDetector *uw_uwaruco_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwUwAruco *self = UW_UWARUCO(base);
  Settings s;
  self->p->settings.copy(self, s);
  uw_detector_set_retry_rejected(base, s.retry_rejected);
  uwar::detect::UwArucoParams p = s.params;
  /* A window of 0 switches its pass off; 1 and 2 are no window (the property's range has
   * to admit 0): refused here, naming the property, before the library would name its
   * parameter. */
  std::vector<int> windows;
  const std::pair<const char *, int> named[] = {
      {"window-small", s.window_small}, {"window-medium", s.window_medium}, {"window-large", s.window_large}};
  for (const auto &[name, w] : named) {
    if (w == 1 || w == 2) {
      *error = std::string("uwaruco: ") + name + "=" + std::to_string(w) +
               " is no threshold window: a window is at least 3 pixels (0 switches the pass off)";
      return nullptr;
    }
    if (w > 0) windows.push_back(w);
  }
  if (windows.empty()) {
    *error = "uwaruco: every threshold window is 0; at least one pass is needed";
    return nullptr;
  }
  p.threshold_windows = windows;
  try {
    auto dict = uwar::detect::resolve_aruco_dictionary(common.dictionary, common.dictionary_file, family);
    return new uwar::detect::UwArucoDetector(dict, p);
  } catch (const uwar::Error &e) {
    *error = e.what();
    return nullptr;
  }
}

/* Flush, new stream, restart: the next frame is searched without last frame's mask. */
static void uw_uwaruco_reset(UwDetector *base) {
  if (uwar::detect::MarkerDetector *d = uw_detector_get_algorithm(base)) d->reset();
}

static void uw_uwaruco_class_init(UwUwArucoClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_uwaruco_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_UWARUCO(o)->p->settings; },
              uw_detector_subclass_settings_changed);
  UW_DETECTOR_CLASS(klass)->create_detector = uw_uwaruco_create_detector;
  UW_DETECTOR_CLASS(klass)->reset = uw_uwaruco_reset;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "UWARUco marker detector",
      "Filter/Analyzer/Video",
      "Detects square fiducial markers under water: masked multi-window thresholding whose mask "
      "follows the previous frame's markers (Čejka et al. 2019)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwaruco, "uwaruco", GST_RANK_NONE, UW_TYPE_UWARUCO);
