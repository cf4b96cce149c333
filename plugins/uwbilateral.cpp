/* uwbilateral: bilateral filter on the luma (the chapter's best: sigma-color 2,
 * sigma-space 4). Algorithm: uwar::enhance::bilateral (lib/core). */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

#define DEFAULT_SIGMA_COLOR 2.0
#define DEFAULT_SIGMA_SPACE 4.0

enum { PROP_0, PROP_SIGMA_COLOR, PROP_SIGMA_SPACE };

namespace {
struct Settings {
  double sigma_color = DEFAULT_SIGMA_COLOR, sigma_space = DEFAULT_SIGMA_SPACE;
};
struct Private {
  Settings settings; /* under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  uwar::imgproc::BilateralFilter filter;
};
}  // namespace

#define UW_TYPE_BILATERAL (uw_bilateral_get_type())
G_DECLARE_FINAL_TYPE(UwBilateral, uw_bilateral, UW, BILATERAL, UwYEnhancer)
struct _UwBilateral {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwBilateral, uw_bilateral, UW_TYPE_Y_ENHANCER);

static void uw_bilateral_init(UwBilateral *self) { self->p = new Private(); }

static void uw_bilateral_finalize(GObject *object) {
  delete UW_BILATERAL(object)->p;
  G_OBJECT_CLASS(uw_bilateral_parent_class)->finalize(object);
}

static void uw_bilateral_set_property(GObject *object, guint prop_id, const GValue *value,
                                      GParamSpec *pspec) {
  UwBilateral *self = UW_BILATERAL(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_SIGMA_COLOR: self->p->settings.sigma_color = g_value_get_double(value); break;
    case PROP_SIGMA_SPACE: self->p->settings.sigma_space = g_value_get_double(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_bilateral_get_property(GObject *object, guint prop_id, GValue *value,
                                      GParamSpec *pspec) {
  UwBilateral *self = UW_BILATERAL(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_SIGMA_COLOR: g_value_set_double(value, self->p->settings.sigma_color); break;
    case PROP_SIGMA_SPACE: g_value_set_double(value, self->p->settings.sigma_space); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_bilateral_snapshot(UwYEnhancer *base) {
  Private *p = UW_BILATERAL(base)->p;
  p->frame = p->settings;
  /* Either sigma 0 leaves only the centre pixel with weight: the identity. */
  return p->frame.sigma_color <= 0.0 || p->frame.sigma_space <= 0.0;
}

static gboolean uw_bilateral_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_BILATERAL(base)->p;
  uwar::enhance::bilateral(y, p->frame.sigma_color, p->frame.sigma_space, p->filter);
  return TRUE;
}

static void uw_bilateral_class_init(UwBilateralClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_bilateral_set_property;
  gobject_class->get_property = uw_bilateral_get_property;
  gobject_class->finalize = uw_bilateral_finalize;
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_bilateral_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_bilateral_process;

  g_object_class_install_property(gobject_class, PROP_SIGMA_COLOR,
      g_param_spec_double("sigma-color", "Sigma colour",
          "Standard deviation of the range (grey-level) weight; 0 is the identity (passthrough)",
          0.0, 255.0, DEFAULT_SIGMA_COLOR, UW_ENHANCER_PARAM_FLAGS));
  g_object_class_install_property(gobject_class, PROP_SIGMA_SPACE,
      g_param_spec_double("sigma-space", "Sigma space",
          "Standard deviation of the spatial weight in pixels (window radius 1.5 sigma); 0 is "
          "the identity (passthrough)",
          0.0, 50.0, DEFAULT_SIGMA_SPACE, UW_ENHANCER_PARAM_FLAGS));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Bilateral filter",
      "Filter/Effect/Video", "Edge-preserving bilateral smoothing of the luma", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwbilateral, "uwbilateral", GST_RANK_NONE, UW_TYPE_BILATERAL);
