/* uwdeblur: unsharp mask on the luma, out = (1 + weight) in - weight Gaussian(in, sigma)
 * (the chapter's best: sigma 2.8, weight 1.9). Algorithm: uwar::enhance::unsharp. */
#include "plugin.h"
#include "uwsettings.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

namespace {
struct Settings {
  double sigma = 2.8, weight = 1.9;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("sigma", "Sigma",
          "Standard deviation in pixels of the Gaussian that is subtracted; 0 is the identity "
          "(passthrough)", &Settings::sigma, 0.0, 50.0, UW_ENHANCER_PARAM_FLAGS),
      uw::number("weight", "Weight",
          "Weight w of out = (1 + w) in - w blur (the chapter uses 1, 1.9, 4); 0 is the "
          "identity (passthrough)", &Settings::weight, 0.0, 20.0, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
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

static gboolean uw_deblur_snapshot(UwYEnhancer *base) {
  Private *p = UW_DEBLUR(base)->p;
  p->settings.copy_locked(p->frame);
  return p->frame.weight == 0.0 || p->frame.sigma <= 0.0;
}

static gboolean uw_deblur_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_DEBLUR(base)->p;
  uwar::enhance::unsharp(y, p->frame.sigma, p->frame.weight, p->blur, p->blurred);
  return TRUE;
}

static void uw_deblur_class_init(UwDeblurClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_deblur_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_DEBLUR(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_deblur_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_deblur_process;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Unsharp-mask deblur",
      "Filter/Effect/Video", "Sharpens the luma with an unsharp mask, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwdeblur, "uwdeblur", GST_RANK_NONE, UW_TYPE_DEBLUR);
