/* uwbcp: bright channel prior restoration (Gao, Wang, Li, Zhang 2016): background light
 * and transmittance from the bright channel of (R, 1-G, 1-B), the transmittance refined
 * by a guided filter, then the haze model inverted. Algorithm: uwar::enhance::BcpEnhancer
 * (lib/core). Window and guided-filter radius are given for 1080 lines and scaled with
 * the frame height, so one setting fits every resolution. */
#include <cmath>

#include "plugin.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/bcp.hpp"
#include "uwar/imgproc/packed_bgr.hpp"

enum { PROP_0, PROP_WINDOW, PROP_GUIDE_RADIUS, PROP_GUIDE_EPS, PROP_T_MIN, PROP_DARK_FRACTION };

#define REFERENCE_HEIGHT 1080.0

namespace {
struct Private {
  uwar::enhance::BcpParams settings; /* under the object lock; sizes at 1080 lines */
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

static void uw_bcp_set_property(GObject *object, guint prop_id, const GValue *value, GParamSpec *pspec) {
  UwBcp *self = UW_BCP(object);
  uwar::enhance::BcpParams &s = self->p->settings;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_WINDOW: s.window = g_value_get_int(value); break;
    case PROP_GUIDE_RADIUS: s.guide_radius = g_value_get_int(value); break;
    case PROP_GUIDE_EPS: s.guide_eps = g_value_get_double(value); break;
    case PROP_T_MIN: s.t_min = g_value_get_double(value); break;
    case PROP_DARK_FRACTION: s.dark_fraction = g_value_get_double(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_bcp_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwBcp *self = UW_BCP(object);
  const uwar::enhance::BcpParams &s = self->p->settings;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_WINDOW: g_value_set_int(value, s.window); break;
    case PROP_GUIDE_RADIUS: g_value_set_int(value, s.guide_radius); break;
    case PROP_GUIDE_EPS: g_value_set_double(value, s.guide_eps); break;
    case PROP_T_MIN: g_value_set_double(value, s.t_min); break;
    case PROP_DARK_FRACTION: g_value_set_double(value, s.dark_fraction); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_bcp_snapshot(UwColorEnhancer *base) {
  Private *p = UW_BCP(base)->p;
  p->frame = p->settings;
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
  gobject_class->set_property = uw_bcp_set_property;
  gobject_class->get_property = uw_bcp_get_property;
  gobject_class->finalize = uw_bcp_finalize;
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_bcp_snapshot;
  ce->process = uw_bcp_process;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING | GST_PARAM_CONTROLLABLE);
  const uwar::enhance::BcpParams d;
  g_object_class_install_property(gobject_class, PROP_WINDOW,
      g_param_spec_int("window", "Window",
          "Side of the bright-channel window at 1080 lines; scaled with the frame height "
          "(rounded, made odd, at least 1)", 1, 255, d.window, rw));
  g_object_class_install_property(gobject_class, PROP_GUIDE_RADIUS,
      g_param_spec_int("guide-radius", "Guided-filter radius",
          "Radius of the guided filter refining the transmittance, at 1080 lines; scaled with "
          "the frame height (at least 1)", 1, 500, d.guide_radius, rw));
  g_object_class_install_property(gobject_class, PROP_GUIDE_EPS,
      g_param_spec_double("guide-eps", "Guided-filter eps",
          "Regularisation of the guided filter, on intensities in [0,1] (larger: smoother)",
          1e-6, 1.0, d.guide_eps, rw));
  g_object_class_install_property(gobject_class, PROP_T_MIN,
      g_param_spec_double("t-min", "Minimum transmittance",
          "Lower bound of the transmittance: caps the amplification at 1/t-min", 0.01, 1.0,
          d.t_min, rw));
  g_object_class_install_property(gobject_class, PROP_DARK_FRACTION,
      g_param_spec_double("dark-fraction", "Dark fraction",
          "Share of the pixels with the darkest bright channel among which the background "
          "light is chosen", 1e-5, 1.0, d.dark_fraction, rw));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Bright channel prior enhancer",
      "Filter/Effect/Video",
      "Underwater restoration by the bright channel prior (Gao et al. 2016) with a guided-filter "
      "transmittance",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwbcp, "uwbcp", GST_RANK_NONE, UW_TYPE_BCP);
