/* apriltagdetect: libapriltag 3's detector, on AprilTag's own families and on OpenCV's
 * ArUco dictionaries (built as AprilTag families at run time, so it runs on the same
 * DICT_6X6_50 markers as every other detector). Algorithm: uwar::detect::AprilTagDetector. */
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/error.hpp"
#include "uwdetector.h"

enum {
  PROP_0,
  PROP_QUAD_DECIMATE,
  PROP_QUAD_SIGMA,
  PROP_THREADS,
  PROP_REFINE_EDGES,
  PROP_DECODE_SHARPENING,
  PROP_MAX_HAMMING,
};

struct _UwAprilTagDetect {
  UwDetector parent;
  uwar::detect::AprilTagParams *params; /* under the object lock; libapriltag's defaults */
  int built_max_hamming;        /* streaming thread: the decode table's */
  int built_threads;            /* streaming thread: the worker pool's */
};

#define UW_TYPE_APRILTAG_DETECT (uw_apriltag_detect_get_type())
G_DECLARE_FINAL_TYPE(UwAprilTagDetect, uw_apriltag_detect, UW, APRILTAG_DETECT, UwDetector)
G_DEFINE_TYPE(UwAprilTagDetect, uw_apriltag_detect, UW_TYPE_DETECTOR);

GST_DEBUG_CATEGORY_STATIC(uw_apriltag_detect_debug);
#define GST_CAT_DEFAULT uw_apriltag_detect_debug

static void uw_apriltag_detect_init(UwAprilTagDetect *self) {
  self->params = new uwar::detect::AprilTagParams();
}

static void uw_apriltag_detect_finalize(GObject *object) {
  delete UW_APRILTAG_DETECT(object)->params;
  G_OBJECT_CLASS(uw_apriltag_detect_parent_class)->finalize(object);
}

static void uw_apriltag_detect_set_property(GObject *object, guint prop_id, const GValue *value,
                                            GParamSpec *pspec) {
  UwAprilTagDetect *self = UW_APRILTAG_DETECT(object);
  uwar::detect::AprilTagParams &p = *self->params;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_QUAD_DECIMATE: p.quad_decimate = (float) g_value_get_double(value); break;
    case PROP_QUAD_SIGMA: p.quad_sigma = (float) g_value_get_double(value); break;
    case PROP_THREADS: p.threads = g_value_get_int(value); break;
    case PROP_REFINE_EDGES: p.refine_edges = g_value_get_boolean(value); break;
    case PROP_DECODE_SHARPENING: p.decode_sharpening = g_value_get_double(value); break;
    case PROP_MAX_HAMMING: p.max_hamming = g_value_get_int(value); break;
    default:
      GST_OBJECT_UNLOCK(self);
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
      return;
  }
  GST_OBJECT_UNLOCK(self);
  uw_detector_settings_changed(UW_DETECTOR(self));
}

static void uw_apriltag_detect_get_property(GObject *object, guint prop_id, GValue *value,
                                            GParamSpec *pspec) {
  UwAprilTagDetect *self = UW_APRILTAG_DETECT(object);
  const uwar::detect::AprilTagParams &p = *self->params;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_QUAD_DECIMATE: g_value_set_double(value, p.quad_decimate); break;
    case PROP_QUAD_SIGMA: g_value_set_double(value, p.quad_sigma); break;
    case PROP_THREADS: g_value_set_int(value, p.threads); break;
    case PROP_REFINE_EDGES: g_value_set_boolean(value, p.refine_edges); break;
    case PROP_DECODE_SHARPENING: g_value_set_double(value, p.decode_sharpening); break;
    case PROP_MAX_HAMMING: g_value_set_int(value, p.max_hamming); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static uwar::detect::MarkerDetector *uw_apriltag_detect_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwAprilTagDetect *self = UW_APRILTAG_DETECT(base);
  GST_OBJECT_LOCK(self);
  const uwar::detect::AprilTagParams params = *self->params;
  GST_OBJECT_UNLOCK(self);
  try {
    auto fam = uwar::detect::AprilTagFamily::resolve(common.dictionary, common.dictionary_file, family);
    auto *det = new uwar::detect::AprilTagDetector(std::move(fam), params);
    self->built_max_hamming = params.max_hamming;
    self->built_threads = params.threads;
    if (det->hamming() < params.max_hamming)
      GST_INFO_OBJECT(self, "family %s corrects at most %d bits (max-hamming %d)",
                      family->c_str(), det->hamming(), params.max_hamming);
    return det;
  } catch (const uwar::Error &e) {
    *error = e.what();
    return nullptr;
  }
}

/* Everything but max-hamming (the decode table) changes in place: a rebuild per change
 * made a new libapriltag worker pool each time, which crashed (issue 20). */
static gboolean uw_apriltag_detect_update(UwDetector *base, uwar::detect::MarkerDetector *algorithm) {
  UwAprilTagDetect *self = UW_APRILTAG_DETECT(base);
  auto *det = dynamic_cast<uwar::detect::AprilTagDetector *>(algorithm);
  GST_OBJECT_LOCK(self);
  const uwar::detect::AprilTagParams params = *self->params;
  GST_OBJECT_UNLOCK(self);
  if (!det || params.max_hamming != self->built_max_hamming) return FALSE;
  if (params.threads != self->built_threads)
    GST_INFO_OBJECT(self, "threads %d takes effect at the next start (now %d)", params.threads,
                    self->built_threads);
  det->update(params);
  return TRUE;
}

static void uw_apriltag_detect_class_init(UwAprilTagDetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_apriltag_detect_set_property;
  gobject_class->get_property = uw_apriltag_detect_get_property;
  gobject_class->finalize = uw_apriltag_detect_finalize;
  UW_DETECTOR_CLASS(klass)->create_detector = uw_apriltag_detect_create_detector;
  UW_DETECTOR_CLASS(klass)->update_detector = uw_apriltag_detect_update;
  GST_DEBUG_CATEGORY_INIT(uw_apriltag_detect_debug, "apriltagdetect", 0, "uwar AprilTag detector");

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING);
  const uwar::detect::AprilTagParams d;
  g_object_class_install_property(gobject_class, PROP_QUAD_DECIMATE,
      g_param_spec_double("quad-decimate", "Quad decimate",
          "Quads are searched on the image shrunk by this factor (1: full resolution); faster "
          "but misses small tags. Corners are refined on the full image when refine-edges is on",
          1.0, 32.0, d.quad_decimate, rw));
  g_object_class_install_property(gobject_class, PROP_QUAD_SIGMA,
      g_param_spec_double("quad-sigma", "Quad sigma",
          "Gaussian blur sigma (pixels) of the image quads are searched on; negative values "
          "sharpen, 0 leaves it as it is", -10.0, 10.0, d.quad_sigma, rw));
  g_object_class_install_property(gobject_class, PROP_THREADS,
      g_param_spec_int("threads", "Threads", "Worker threads of libapriltag; read at start (a new "
          "count while PLAYING would need a new libapriltag worker pool, which can crash)", 1, 64, d.threads,
          (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)));
  g_object_class_install_property(gobject_class, PROP_REFINE_EDGES,
      g_param_spec_boolean("refine-edges", "Refine edges",
          "Snap the quad edges to the strongest gradients of the full-resolution image",
          d.refine_edges, rw));
  g_object_class_install_property(gobject_class, PROP_DECODE_SHARPENING,
      g_param_spec_double("decode-sharpening", "Decode sharpening",
          "Sharpening applied to the sampled bit values before decoding (helps small tags)",
          0.0, 10.0, d.decode_sharpening, rw));
  g_object_class_install_property(gobject_class, PROP_MAX_HAMMING,
      g_param_spec_int("max-hamming", "Max hamming",
          "Most bit errors corrected when decoding; capped at an ArUco dictionary's "
          "maxCorrectionBits, and at 1 for tagStandard52h13, tagCircle49h12 and tagCustom48h12 "
          "(their decode tables would need gigabytes)", 0, 3, d.max_hamming, rw));

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "AprilTag marker detector",
      "Filter/Analyzer/Video",
      "Detects AprilTag families and ArUco dictionaries with libapriltag 3",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(apriltagdetect, "apriltagdetect", GST_RANK_NONE, UW_TYPE_APRILTAG_DETECT);
