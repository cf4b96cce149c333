/* uwgaussian: Gaussian filter on the luma (the chapter's best: sigma 0.4).
 * Algorithm: uwar::enhance::gaussian (lib/core). */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwsettings.h"
#include "uwar/enhance/filters.hpp"

namespace {
struct Settings {
  double sigma = 0.4;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("sigma", "Sigma",
          "Standard deviation of the Gaussian in pixels (kernel about 6 sigma + 1 wide); "
          "0 is the identity and makes the element passthrough",
          &Settings::sigma, 0.0, 50.0, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  Settings frame;                  /* this frame's copy, streaming thread */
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

static gboolean uw_gaussian_snapshot(UwYEnhancer *base) {
  Private *p = UW_GAUSSIAN(base)->p;
  p->settings.copy_locked(p->frame);
  return p->frame.sigma <= 0.0;
}

static gboolean uw_gaussian_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_GAUSSIAN(base)->p;
  uwar::enhance::gaussian(y, p->frame.sigma, p->blur);
  return TRUE;
}

static void uw_gaussian_class_init(UwGaussianClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_gaussian_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_GAUSSIAN(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_gaussian_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_gaussian_process;
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Gaussian filter",
      "Filter/Effect/Video", "Gaussian smoothing of the luma, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwgaussian, "uwgaussian", GST_RANK_NONE, UW_TYPE_GAUSSIAN);
