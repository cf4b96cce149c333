/* uwaruco: UWARUco, ArUco adapted to underwater images (Čejka et al., Remote Sensing
 * 11(4):459, 2019): masked multi-window thresholding whose mask follows the markers of the
 * previous frame. Algorithm: uwar::detect::UwArucoDetector (lib/core); docs/uwaruco.md. */
#include "uwdetector.h"

#include "uwar/detect/detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/error.hpp"

enum {
  PROP_0,
  PROP_WINDOW_SMALL,
  PROP_WINDOW_MEDIUM,
  PROP_WINDOW_LARGE,
  PROP_THRESHOLD_CONSTANT,
  PROP_BLOCK_SIZE,
  PROP_MASK_RADIUS,
  PROP_FEEDBACK,
  PROP_BRIGHTNESS_FACTOR,
  PROP_NOISE_FACTOR,
  PROP_BRIGHTNESS_THRESHOLD,
  PROP_NOISE_THRESHOLD,
  PROP_MIN_MARKER_PERIMETER_RATE,
  PROP_SUBPIX,
  PROP_SUBPIX_WINDOW_RATE,
  PROP_MAX_SEARCH_SIDE,
};

struct _UwUwAruco {
  UwDetector parent;
  uwar::detect::UwArucoParams *params; /* under the object lock; windows: 3 entries, 0 = unused */
};

#define UW_TYPE_UWARUCO (uw_uwaruco_get_type())
G_DECLARE_FINAL_TYPE(UwUwAruco, uw_uwaruco, UW, UWARUCO, UwDetector)
G_DEFINE_TYPE(UwUwAruco, uw_uwaruco, UW_TYPE_DETECTOR);

static void uw_uwaruco_init(UwUwAruco *self) { self->params = new uwar::detect::UwArucoParams(); }

static void uw_uwaruco_finalize(GObject *object) {
  delete UW_UWARUCO(object)->params;
  G_OBJECT_CLASS(uw_uwaruco_parent_class)->finalize(object);
}

static void uw_uwaruco_set_property(GObject *object, guint prop_id, const GValue *value,
                                    GParamSpec *pspec) {
  UwUwAruco *self = UW_UWARUCO(object);
  uwar::detect::UwArucoParams &p = *self->params;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_WINDOW_SMALL:
    case PROP_WINDOW_MEDIUM:
    case PROP_WINDOW_LARGE:
      p.threshold_windows[prop_id - PROP_WINDOW_SMALL] = g_value_get_int(value);
      break;
    case PROP_THRESHOLD_CONSTANT: p.threshold_constant = g_value_get_double(value); break;
    case PROP_BLOCK_SIZE: p.block_size = g_value_get_int(value); break;
    case PROP_MASK_RADIUS: p.mask_radius = g_value_get_int(value); break;
    case PROP_FEEDBACK: p.feedback = g_value_get_boolean(value); break;
    case PROP_BRIGHTNESS_FACTOR: p.brightness_factor = g_value_get_double(value); break;
    case PROP_NOISE_FACTOR: p.noise_factor = g_value_get_double(value); break;
    case PROP_BRIGHTNESS_THRESHOLD: p.fixed_brightness_threshold = g_value_get_double(value); break;
    case PROP_NOISE_THRESHOLD: p.fixed_noise_threshold = g_value_get_double(value); break;
    case PROP_MIN_MARKER_PERIMETER_RATE: p.min_marker_perimeter_rate = g_value_get_double(value); break;
    case PROP_SUBPIX: p.subpix = g_value_get_boolean(value); break;
    case PROP_SUBPIX_WINDOW_RATE: p.subpix_window_rate = g_value_get_double(value); break;
    case PROP_MAX_SEARCH_SIDE: p.max_search_side = g_value_get_int(value); break;
    default:
      GST_OBJECT_UNLOCK(self);
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
      return;
  }
  GST_OBJECT_UNLOCK(self);
  uw_detector_settings_changed(UW_DETECTOR(self));
}

static void uw_uwaruco_get_property(GObject *object, guint prop_id, GValue *value,
                                    GParamSpec *pspec) {
  UwUwAruco *self = UW_UWARUCO(object);
  const uwar::detect::UwArucoParams &p = *self->params;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_WINDOW_SMALL:
    case PROP_WINDOW_MEDIUM:
    case PROP_WINDOW_LARGE:
      g_value_set_int(value, p.threshold_windows[prop_id - PROP_WINDOW_SMALL]);
      break;
    case PROP_THRESHOLD_CONSTANT: g_value_set_double(value, p.threshold_constant); break;
    case PROP_BLOCK_SIZE: g_value_set_int(value, p.block_size); break;
    case PROP_MASK_RADIUS: g_value_set_int(value, p.mask_radius); break;
    case PROP_FEEDBACK: g_value_set_boolean(value, p.feedback); break;
    case PROP_BRIGHTNESS_FACTOR: g_value_set_double(value, p.brightness_factor); break;
    case PROP_NOISE_FACTOR: g_value_set_double(value, p.noise_factor); break;
    case PROP_BRIGHTNESS_THRESHOLD: g_value_set_double(value, p.fixed_brightness_threshold); break;
    case PROP_NOISE_THRESHOLD: g_value_set_double(value, p.fixed_noise_threshold); break;
    case PROP_MIN_MARKER_PERIMETER_RATE: g_value_set_double(value, p.min_marker_perimeter_rate); break;
    case PROP_SUBPIX: g_value_set_boolean(value, p.subpix); break;
    case PROP_SUBPIX_WINDOW_RATE: g_value_set_double(value, p.subpix_window_rate); break;
    case PROP_MAX_SEARCH_SIDE: g_value_set_int(value, p.max_search_side); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static uwar::detect::MarkerDetector *uw_uwaruco_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwUwAruco *self = UW_UWARUCO(base);
  GST_OBJECT_LOCK(self);
  uwar::detect::UwArucoParams p = *self->params;
  GST_OBJECT_UNLOCK(self);
  /* A window of 0 switches its pass off. */
  std::vector<int> windows;
  for (int w : p.threshold_windows)
    if (w > 0) windows.push_back(w);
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
  gobject_class->set_property = uw_uwaruco_set_property;
  gobject_class->get_property = uw_uwaruco_get_property;
  gobject_class->finalize = uw_uwaruco_finalize;
  UW_DETECTOR_CLASS(klass)->create_detector = uw_uwaruco_create_detector;
  UW_DETECTOR_CLASS(klass)->reset = uw_uwaruco_reset;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING);
  const uwar::detect::UwArucoParams d;
  const char *window_names[] = {"window-small", "window-medium", "window-large"};
  const char *window_blurbs[] = {
      "Window of the first adaptive-threshold pass at 1080p (scaled with the longer image side, "
      "odd, at least 3); 0 switches the pass off",
      "Window of the second adaptive-threshold pass at 1080p; 0 switches the pass off",
      "Window of the third adaptive-threshold pass at 1080p; 0 switches the pass off"};
  for (int i = 0; i < 3; i++)
    g_object_class_install_property(gobject_class, PROP_WINDOW_SMALL + i,
        g_param_spec_int(window_names[i], window_names[i], window_blurbs[i], 0, 1001,
                         d.threshold_windows[i], rw));
  g_object_class_install_property(gobject_class, PROP_THRESHOLD_CONSTANT,
      g_param_spec_double("threshold-constant", "Threshold constant",
          "Grey levels below the window's mean a pixel must be to count as dark", -255, 255,
          d.threshold_constant, rw));
  g_object_class_install_property(gobject_class, PROP_BLOCK_SIZE,
      g_param_spec_int("block-size", "Block size",
          "Side of the mask's min/max blocks at 1080p (pixels, scaled with the image)", 2, 256,
          d.block_size, rw));
  g_object_class_install_property(gobject_class, PROP_MASK_RADIUS,
      g_param_spec_int("mask-radius", "Mask radius",
          "Neighbouring blocks on each side over which block minima are eroded and maxima dilated",
          0, 16, d.mask_radius, rw));
  g_object_class_install_property(gobject_class, PROP_FEEDBACK,
      g_param_spec_boolean("feedback", "Feedback",
          "Set the mask's thresholds from the markers of the previous frame (no marker: no mask); "
          "when off, brightness-threshold and noise-threshold are used", d.feedback, rw));
  g_object_class_install_property(gobject_class, PROP_BRIGHTNESS_FACTOR,
      g_param_spec_double("brightness-factor", "Brightness factor",
          "Feedback: brightness threshold = this x the dimmest previous marker's brightest pixel",
          0, 1, d.brightness_factor, rw));
  g_object_class_install_property(gobject_class, PROP_NOISE_FACTOR,
      g_param_spec_double("noise-factor", "Noise factor",
          "Feedback: noise threshold = this x the lowest previous marker contrast (max - min)",
          0, 1, d.noise_factor, rw));
  g_object_class_install_property(gobject_class, PROP_BRIGHTNESS_THRESHOLD,
      g_param_spec_double("brightness-threshold", "Brightness threshold",
          "Without feedback: blocks whose neighbourhood maximum is below this are masked off "
          "(0 with noise-threshold 0: no mask)", 0, 255, d.fixed_brightness_threshold, rw));
  g_object_class_install_property(gobject_class, PROP_NOISE_THRESHOLD,
      g_param_spec_double("noise-threshold", "Noise threshold",
          "Without feedback: blocks whose neighbourhood max - min is below this are masked off",
          0, 255, d.fixed_noise_threshold, rw));
  g_object_class_install_property(gobject_class, PROP_MIN_MARKER_PERIMETER_RATE,
      g_param_spec_double("min-marker-perimeter-rate", "Min marker perimeter rate",
          "Smallest marker perimeter, relative to the longer image side", 0.001, 4.0,
          d.min_marker_perimeter_rate, rw));
  g_object_class_install_property(gobject_class, PROP_SUBPIX,
      g_param_spec_boolean("subpix", "Sub-pixel corners",
          "Refine the corners with cv::cornerSubPix", d.subpix, rw));
  g_object_class_install_property(gobject_class, PROP_SUBPIX_WINDOW_RATE,
      g_param_spec_double("subpix-window-rate", "Sub-pixel window rate",
          "Half-window of the corner refinement as a fraction of the marker's cell side "
          "(at least 2 pixels)", 0.05, 2.0, d.subpix_window_rate, rw));

  g_object_class_install_property(gobject_class, PROP_MAX_SEARCH_SIDE,
      g_param_spec_int("max-search-side", "Max search side",
          "Frames whose longer side exceeds this are searched for contours in a copy shrunk to it "
          "(area average; bits and corners are read in the full frame); windows and blocks scale "
          "with it; 0 never shrinks", 0, 65536, d.max_search_side, rw));

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "UWARUco marker detector",
      "Filter/Analyzer/Video",
      "Detects square fiducial markers under water: masked multi-window thresholding whose mask "
      "follows the previous frame's markers (Čejka et al. 2019)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwaruco, "uwaruco", GST_RANK_NONE, UW_TYPE_UWARUCO);
