/* uwbilateral: bilateral filter on the luma (the chapter's best: sigma-color 2,
 * sigma-space 4). Algorithm: uwar::enhance::bilateral (lib/core). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

namespace {
struct Settings {
  double sigma_color = 2.0, sigma_space = 4.0;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("sigma-color", "Sigma colour",
          "Standard deviation of the range (grey-level) weight; 0 is the identity (passthrough)",
          &Settings::sigma_color, 0.0, 255.0, UW_ENHANCER_PARAM_FLAGS),
      uw::number("sigma-space", "Sigma space",
          "Standard deviation of the spatial weight in pixels (window radius 1.5 sigma); 0 is "
          "the identity (passthrough)",
          &Settings::sigma_space, 0.0, 50.0, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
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

static gboolean uw_bilateral_snapshot(UwYEnhancer *base) {
  Private *p = UW_BILATERAL(base)->p;
  p->settings.copy_locked(p->frame);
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
  gobject_class->finalize = uw_bilateral_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_BILATERAL(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_bilateral_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_bilateral_process;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Bilateral filter",
      "Filter/Effect/Video", "Edge-preserving bilateral smoothing of the luma", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwbilateral, "uwbilateral", GST_RANK_NONE, UW_TYPE_BILATERAL);
