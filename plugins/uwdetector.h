/* UwDetector: the base class of every marker detector element.
 *
 * It owns everything but the algorithm: caps (luma-plane and packed RGB formats),
 * read-only mapping (never a pixel copy, also behind a tee), the grey view, the
 * marker and timing metas, the "uw-markers" message, the upstream quads event and
 * the optional ROI metas. A subclass only builds a uwar::detect::MarkerDetector from its
 * settings (create_detector), which the base calls at start and whenever a property
 * changed, and may reset frame-to-frame state (reset).
 */
#pragma once

#include <memory>
#include <string>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>

#include "uwar/detect/detector.hpp"
#include "uwar/marker.hpp"
#include "uwsettings.h"

G_BEGIN_DECLS

#define UW_TYPE_DETECTOR (uw_detector_get_type())
G_DECLARE_DERIVABLE_TYPE(UwDetector, uw_detector, UW, DETECTOR, GstBaseTransform)

/* The settings every detector shares, copied under the object lock. */
struct UwDetectorSettings {
  std::string dictionary;       /* name, e.g. DICT_6X6_50 or tag36h11 */
  std::string dictionary_file;  /* OpenCV custom dictionary YAML; overrides dictionary */
};

struct _UwDetectorClass {
  GstBaseTransformClass parent_class;

  /* Builds the algorithm from the current settings (take the object lock to read the
   * subclass's own). Sets *family to the name markers are reported under. Returns NULL
   * and sets *error to a message naming the bad value or file on failure (RESOURCE/SETTINGS),
   * or leaves *error empty when it posted the error itself (e.g. uw_check_input_file). */
  uwar::detect::MarkerDetector *(*create_detector)(UwDetector *self, const UwDetectorSettings &settings,
                                           std::string *family, std::string *error);
  /* Optional: forget frame-to-frame state (flush, new stream, restart). */
  void (*reset)(UwDetector *self);
  /* Optional: FALSE, with *error saying why, when @algorithm (just built) cannot run on
   * width x height frames. Called at caps and after every rebuild; the base posts
   * RESOURCE/SETTINGS and refuses the caps (or fails the stream). */
  /* Optional: apply changed subclass settings to @algorithm in place (no rebuild) and
   * return TRUE, or FALSE when it must be rebuilt. Called instead of create_detector when
   * only the subclass's own settings changed (streaming thread). */
  gboolean (*update_detector)(UwDetector *self, uwar::detect::MarkerDetector *algorithm);
  gboolean (*check_frame_size)(UwDetector *self, uwar::detect::MarkerDetector *algorithm, int width,
                               int height, std::string *error);
};

/* Call when a subclass's setting changed (any thread): the detector is rebuilt (or
 * updated, update_detector) before the next frame. */
void uw_detector_settings_changed(UwDetector *self);
/* The same, as the on_set hook of a subclass's uw::install. */
void uw_detector_subclass_settings_changed(GObject *object, unsigned group);

/* For subclasses that keep their C++ detector: the one built last (streaming thread). */
uwar::detect::MarkerDetector *uw_detector_get_algorithm(UwDetector *self);

G_END_DECLS

/* retry-rejected (uwar::RejectedRetry after detect(), before board recovery and the quads
 * event): a row of the subclasses whose detector fills rejected(), over a bool of their
 * settings whose initialiser is their default; in their table with
 * uw_detector_subclass_settings_changed as the hook, so a change rebuilds (or updates) the
 * detector. Their create_detector (and update_detector) pass the value they copied to
 * uw_detector_set_retry_rejected (streaming thread); the base then builds the retry for the
 * detector's dictionary, or drops it. */
template <typename S>
uw::Row uw_detector_retry_rejected_row(bool S::*field) {
  return uw::boolean("retry-rejected", "Retry rejected",
      "Decode the candidates the detector rejected a second time, each on a patch of its region stretched by "
      "the region's own histogram (1st/99th percentiles to 0..255): low-contrast markers (flagged recovered)",
      field, (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING));
}
void uw_detector_set_retry_rejected(UwDetector *self, bool on);
