/* uwdeblur: unsharp mask on the luma, out = (1 + weight) in - weight Gaussian(in, sigma)
 * (the chapter's best: sigma 2.8, weight 1.9). Algorithm: uwar::enhance::unsharp. */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

#define DEFAULT_SIGMA 2.8
#define DEFAULT_WEIGHT 1.9

enum { PROP_0, PROP_SIGMA, PROP_WEIGHT };

namespace {
struct Settings {
  double sigma = DEFAULT_SIGMA, weight = DEFAULT_WEIGHT;
};
struct Private {
  Settings settings; /* under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  uwar::imgproc::GaussianBlur blur; /* streaming thread */
  cv::Mat blurred;
};
}  // namespace

#define UW_TYPE_DEBLUR (uw_deblur_get_type())
G_DECLARE_FINAL_TYPE(UwDeblur, uw_deblur, UW, DEBLUR, UwYEnhancer)
struct _UwDeblur {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwDeblur, uw_deblur, UW_TYPE_Y_ENHANCER);

static void uw_deblur_init(UwDeblur *self) { self->p = new Private(); }

static void uw_deblur_finalize(GObject *object) {
  delete UW_DEBLUR(object)->p;
  G_OBJECT_CLASS(uw_deblur_parent_class)->finalize(object);
}

static void uw_deblur_set_property(GObject *object, guint prop_id, const GValue *value,
                                   GParamSpec *pspec) {
  UwDeblur *self = UW_DEBLUR(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_SIGMA: self->p->settings.sigma = g_value_get_double(value); break;
    case PROP_WEIGHT: self->p->settings.weight = g_value_get_double(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_deblur_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwDeblur *self = UW_DEBLUR(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_SIGMA: g_value_set_double(value, self->p->settings.sigma); break;
    case PROP_WEIGHT: g_value_set_double(value, self->p->settings.weight); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_deblur_snapshot(UwYEnhancer *base) {
  Private *p = UW_DEBLUR(base)->p;
  p->frame = p->settings;
  return p->frame.weight == 0.0 || p->frame.sigma <= 0.0;
}

static gboolean uw_deblur_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_DEBLUR(base)->p;
  uwar::enhance::unsharp(y, p->frame.sigma, p->frame.weight, p->blur, p->blurred);
  return TRUE;
}

static void uw_deblur_class_init(UwDeblurClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_deblur_set_property;
  gobject_class->get_property = uw_deblur_get_property;
  gobject_class->finalize = uw_deblur_finalize;
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_deblur_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_deblur_process;

  g_object_class_install_property(gobject_class, PROP_SIGMA,
      g_param_spec_double("sigma", "Sigma",
          "Standard deviation in pixels of the Gaussian that is subtracted; 0 is the identity "
          "(passthrough)", 0.0, 50.0, DEFAULT_SIGMA, UW_ENHANCER_PARAM_FLAGS));
  g_object_class_install_property(gobject_class, PROP_WEIGHT,
      g_param_spec_double("weight", "Weight",
          "Weight w of out = (1 + w) in - w blur (the chapter uses 1, 1.9, 4); 0 is the "
          "identity (passthrough)", 0.0, 20.0, DEFAULT_WEIGHT, UW_ENHANCER_PARAM_FLAGS));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Unsharp-mask deblur",
      "Filter/Effect/Video", "Sharpens the luma with an unsharp mask, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwdeblur, "uwdeblur", GST_RANK_NONE, UW_TYPE_DEBLUR);
