/* uwgaussian: Gaussian filter on the luma (the chapter's best: sigma 0.4).
 * Algorithm: uwar::enhance::gaussian (lib/core). */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

#define DEFAULT_SIGMA 0.4

enum { PROP_0, PROP_SIGMA };

namespace {
struct Settings {
  double sigma = DEFAULT_SIGMA;
};
struct Private {
  Settings settings; /* under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  uwar::imgproc::GaussianBlur blur; /* streaming thread */
};
}  // namespace

#define UW_TYPE_GAUSSIAN (uw_gaussian_get_type())
G_DECLARE_FINAL_TYPE(UwGaussian, uw_gaussian, UW, GAUSSIAN, UwYEnhancer)
struct _UwGaussian {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwGaussian, uw_gaussian, UW_TYPE_Y_ENHANCER);

static void uw_gaussian_init(UwGaussian *self) { self->p = new Private(); }

static void uw_gaussian_finalize(GObject *object) {
  delete UW_GAUSSIAN(object)->p;
  G_OBJECT_CLASS(uw_gaussian_parent_class)->finalize(object);
}

static void uw_gaussian_set_property(GObject *object, guint prop_id, const GValue *value,
                                     GParamSpec *pspec) {
  UwGaussian *self = UW_GAUSSIAN(object);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_SIGMA) self->p->settings.sigma = g_value_get_double(value);
  else G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  GST_OBJECT_UNLOCK(self);
}

static void uw_gaussian_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwGaussian *self = UW_GAUSSIAN(object);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_SIGMA) g_value_set_double(value, self->p->settings.sigma);
  else G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_gaussian_snapshot(UwYEnhancer *base) {
  Private *p = UW_GAUSSIAN(base)->p;
  p->frame = p->settings;
  return p->frame.sigma <= 0.0;
}

static gboolean uw_gaussian_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_GAUSSIAN(base)->p;
  uwar::enhance::gaussian(y, p->frame.sigma, p->blur);
  return TRUE;
}

static void uw_gaussian_class_init(UwGaussianClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_gaussian_set_property;
  gobject_class->get_property = uw_gaussian_get_property;
  gobject_class->finalize = uw_gaussian_finalize;
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_gaussian_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_gaussian_process;

  g_object_class_install_property(gobject_class, PROP_SIGMA,
      g_param_spec_double("sigma", "Sigma",
          "Standard deviation of the Gaussian in pixels (kernel about 6 sigma + 1 wide); "
          "0 is the identity and makes the element passthrough",
          0.0, 50.0, DEFAULT_SIGMA, UW_ENHANCER_PARAM_FLAGS));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Gaussian filter",
      "Filter/Effect/Video", "Gaussian smoothing of the luma, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwgaussian, "uwgaussian", GST_RANK_NONE, UW_TYPE_GAUSSIAN);
