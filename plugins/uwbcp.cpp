/* uwbcp: bright channel prior restoration (Gao, Wang, Li, Zhang 2016): background light
 * and transmittance from the bright channel of (R, 1-G, 1-B), the transmittance refined
 * by a guided filter, then the haze model inverted. Algorithm: uwar::enhance::BcpEnhancer
 * (lib/core). Window and guided-filter radius are given for 1080 lines and scaled with
 * the frame height, so one setting fits every resolution. */
#include <cmath>

#include "plugin.h"
#include "uwsettings.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/bcp.hpp"
#include "uwar/imgproc/packed_bgr.hpp"

#define REFERENCE_HEIGHT 1080.0

namespace {
using Settings = uwar::enhance::BcpParams; /* the defaults are the library's */
const uw::Table<Settings> &table() {
  const GParamFlags rw = UW_ENHANCER_PARAM_FLAGS;
  static const auto &t = *new uw::Table<Settings>{
      uw::number("window", "Window",
          "Side of the bright-channel window at 1080 lines; scaled with the frame height "
          "(rounded, made odd, at least 1)", &Settings::window, 1, 255, rw),
      uw::number("guide-radius", "Guided-filter radius",
          "Radius of the guided filter refining the transmittance, at 1080 lines; scaled with "
          "the frame height (at least 1)", &Settings::guide_radius, 1, 500, rw),
      uw::number("guide-eps", "Guided-filter eps",
          "Regularisation of the guided filter, on intensities in [0,1] (larger: smoother)", &Settings::guide_eps,
          1e-6, 1.0, rw),
      uw::number("t-min", "Minimum transmittance",
          "Lower bound of the transmittance: caps the amplification at 1/t-min", &Settings::t_min, 0.01, 1.0, rw),
      uw::number("dark-fraction", "Dark fraction",
          "Share of the pixels with the darkest bright channel among which the background "
          "light is chosen", &Settings::dark_fraction, 1e-5, 1.0, rw),
  };
  return t;
}
struct Private {
  uw::Settings<uwar::enhance::BcpParams> settings; /* the properties, under the object lock; sizes at 1080 lines */
  uwar::enhance::BcpParams frame;    /* this frame's copy, streaming thread */
  uwar::enhance::BcpEnhancer bcp;
  cv::Mat bgr_in, bgr_out;
};

/* A size given for 1080 lines, at `rows` lines: at least 1, odd when asked. */
int scaled(int at_1080, int rows, bool odd) {
  int v = std::max(1, (int) std::lround(at_1080 * rows / REFERENCE_HEIGHT));
  if (odd && v % 2 == 0) ++v;
  return v;
}
}  // namespace

#define UW_TYPE_BCP (uw_bcp_get_type())
G_DECLARE_FINAL_TYPE(UwBcp, uw_bcp, UW, BCP, UwColorEnhancer)
struct _UwBcp {
  UwColorEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwBcp, uw_bcp, UW_TYPE_COLOR_ENHANCER);

static void uw_bcp_init(UwBcp *self) { self->p = new Private(); }

static void uw_bcp_finalize(GObject *object) {
  delete UW_BCP(object)->p;
  G_OBJECT_CLASS(uw_bcp_parent_class)->finalize(object);
}

static gboolean uw_bcp_snapshot(UwColorEnhancer *base) {
  Private *p = UW_BCP(base)->p;
  p->settings.copy_locked(p->frame);
  return FALSE;  /* t_min = 1 would be an identity only if A were: never one */
}

static gboolean uw_bcp_process(UwColorEnhancer *base, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                               std::string *error) {
  Private *p = UW_BCP(base)->p;
  uwar::enhance::BcpParams s = p->frame;
  s.window = scaled(s.window, image.rows, true);
  s.guide_radius = scaled(s.guide_radius, image.rows, false);
  if (s != p->bcp.params()) p->bcp.set_params(s);
  const bool bgr = uwar::imgproc::is_bgr(layout);
  if (!bgr) uwar::imgproc::packed_to_bgr(image, layout, p->bgr_in);
  p->bcp.apply(bgr ? image : p->bgr_in, p->bgr_out);
  uwar::imgproc::bgr_to_packed(p->bgr_out, layout, image);
  (void) error;
  return TRUE;
}

static void uw_bcp_class_init(UwBcpClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_bcp_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_BCP(o)->p->settings; });
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_bcp_snapshot;
  ce->process = uw_bcp_process;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Bright channel prior enhancer",
      "Filter/Effect/Video",
      "Underwater restoration by the bright channel prior (Gao et al. 2016) with a guided-filter "
      "transmittance",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwbcp, "uwbcp", GST_RANK_NONE, UW_TYPE_BCP);
