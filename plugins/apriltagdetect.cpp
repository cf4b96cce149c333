/* apriltagdetect: libapriltag 3's detector, on AprilTag's own families and on OpenCV's
 * ArUco dictionaries (built as AprilTag families at run time, so it runs on the same
 * DICT_6X6_50 markers as every other detector). Algorithm: uwar::detect::AprilTagDetector. */
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/error.hpp"
#include "uwdetector.h"
#include "uwsettings.h"

namespace {
using Settings = uwar::detect::AprilTagParams; /* libapriltag's defaults */

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>{
      uw::number("quad-decimate", "Quad decimate",
          "Quads are searched on the image shrunk by this factor (1: full resolution); faster "
          "but misses small tags. Corners are refined on the full image when refine-edges is on",
          &Settings::quad_decimate, 1.0, 32.0, rw),
      uw::number("quad-sigma", "Quad sigma",
          "Gaussian blur sigma (pixels) of the image quads are searched on; negative values "
          "sharpen, 0 leaves it as it is", &Settings::quad_sigma, -10.0, 10.0, rw),
      uw::number("threads", "Threads", "Worker threads of libapriltag; read at start (a new "
          "count while PLAYING would need a new libapriltag worker pool, which can crash)", &Settings::threads, 1, 64,
          (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)),
      uw::boolean("refine-edges", "Refine edges",
          "Snap the quad edges to the strongest gradients of the full-resolution image", &Settings::refine_edges, rw),
      uw::number("decode-sharpening", "Decode sharpening",
          "Sharpening applied to the sampled bit values before decoding (helps small tags)",
          &Settings::decode_sharpening, 0.0, 10.0, rw),
      uw::number("max-hamming", "Max hamming",
          "Most bit errors corrected when decoding; capped at an ArUco dictionary's "
          "maxCorrectionBits, and at 1 for tagStandard52h13, tagCircle49h12 and tagCustom48h12 "
          "(their decode tables would need gigabytes)", &Settings::max_hamming, 0, 3, rw),
  };
  return t;
}

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  int built_max_hamming = 0;       /* streaming thread: the decode table's */
  int built_threads = 0;           /* streaming thread: the worker pool's */
};
}  // namespace

struct _UwAprilTagDetect {
  UwDetector parent;
  Private *p;
};

#define UW_TYPE_APRILTAG_DETECT (uw_apriltag_detect_get_type())
G_DECLARE_FINAL_TYPE(UwAprilTagDetect, uw_apriltag_detect, UW, APRILTAG_DETECT, UwDetector)
G_DEFINE_TYPE(UwAprilTagDetect, uw_apriltag_detect, UW_TYPE_DETECTOR);

GST_DEBUG_CATEGORY_STATIC(uw_apriltag_detect_debug);
#define GST_CAT_DEFAULT uw_apriltag_detect_debug

static void uw_apriltag_detect_init(UwAprilTagDetect *self) { self->p = new Private(); }

static void uw_apriltag_detect_finalize(GObject *object) {
  delete UW_APRILTAG_DETECT(object)->p;
  G_OBJECT_CLASS(uw_apriltag_detect_parent_class)->finalize(object);
}

static uwar::detect::MarkerDetector *uw_apriltag_detect_create_detector(UwDetector *base,
    const UwDetectorSettings &common, std::string *family, std::string *error) {
  UwAprilTagDetect *self = UW_APRILTAG_DETECT(base);
  uwar::detect::AprilTagParams params;
  self->p->settings.copy(self, params);
  try {
    auto fam = uwar::detect::AprilTagFamily::resolve(common.dictionary, common.dictionary_file, family);
    auto *det = new uwar::detect::AprilTagDetector(std::move(fam), params);
    self->p->built_max_hamming = params.max_hamming;
    self->p->built_threads = params.threads;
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
  uwar::detect::AprilTagParams params;
  self->p->settings.copy(self, params);
  if (!det || params.max_hamming != self->p->built_max_hamming) return FALSE;
  if (params.threads != self->p->built_threads)
    GST_INFO_OBJECT(self, "threads %d takes effect at the next start (now %d)", params.threads,
                    self->p->built_threads);
  det->update(params);
  return TRUE;
}

static void uw_apriltag_detect_class_init(UwAprilTagDetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_apriltag_detect_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_APRILTAG_DETECT(o)->p->settings; },
              uw_detector_subclass_settings_changed);
  UW_DETECTOR_CLASS(klass)->create_detector = uw_apriltag_detect_create_detector;
  UW_DETECTOR_CLASS(klass)->update_detector = uw_apriltag_detect_update;
  GST_DEBUG_CATEGORY_INIT(uw_apriltag_detect_debug, "apriltagdetect", 0, "uwar AprilTag detector");

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "AprilTag marker detector",
      "Filter/Analyzer/Video",
      "Detects AprilTag families and ArUco dictionaries with libapriltag 3",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(apriltagdetect, "apriltagdetect", GST_RANK_NONE, UW_TYPE_APRILTAG_DETECT);
