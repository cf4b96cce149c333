/* uwwb: percentile white balancing (the chapter's "WB"). Per colour channel, the
 * black-th and white-th percentiles of the channel's histogram over the whole frame are
 * stretched to 0 and 255. Algorithm: uwar::enhance::white_balance (lib/core). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/white_balance.hpp"

namespace {
struct Settings {
  double black = 2.0, white = 98.0;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("black-percentile", "Black percentile",
          "Percentile of each channel's histogram mapped to 0 (the chapter uses 0, 2, 3); must be "
          "below white-percentile", &Settings::black, 0.0, 100.0, UW_ENHANCER_PARAM_FLAGS),
      uw::number("white-percentile", "White percentile",
          "Percentile of each channel's histogram mapped to 255 (the chapter uses 100, 98, 97)",
          &Settings::white, 0.0, 100.0, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  uwar::enhance::RgbHistograms hist;
  cv::Mat lut;
};
}  // namespace

#define UW_TYPE_WB (uw_wb_get_type())
G_DECLARE_FINAL_TYPE(UwWb, uw_wb, UW, WB, UwColorEnhancer)
struct _UwWb {
  UwColorEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwWb, uw_wb, UW_TYPE_COLOR_ENHANCER);

static void uw_wb_init(UwWb *self) { self->p = new Private(); }

static void uw_wb_finalize(GObject *object) {
  delete UW_WB(object)->p;
  G_OBJECT_CLASS(uw_wb_parent_class)->finalize(object);
}

static gboolean uw_wb_check(UwColorEnhancer *base, int, int, std::string *error) {
  const Settings &s = UW_WB(base)->p->settings.value;
  *error = uwar::enhance::percentile_problem(s.black, s.white);
  return error->empty();
}

static gboolean uw_wb_snapshot(UwColorEnhancer *base) {
  UwWb *self = UW_WB(base);
  self->p->settings.copy_locked(self->p->frame);
  return FALSE;  /* even 0/100 stretches min..max: never an identity */
}

static gboolean uw_wb_process(UwColorEnhancer *base, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                              std::string *error) {
  Private *p = UW_WB(base)->p;
  const Settings &s = p->frame;
  *error = uwar::enhance::percentile_problem(s.black, s.white);  /* changed while playing */
  if (!error->empty()) return FALSE;
  uwar::enhance::white_balance(image, layout, s.black, s.white, p->hist, p->lut);
  return TRUE;
}

static void uw_wb_class_init(UwWbClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_wb_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_WB(o)->p->settings; });
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_wb_snapshot;
  ce->process = uw_wb_process;
  ce->check = uw_wb_check;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Percentile white balance",
      "Filter/Effect/Video", "Stretches each colour channel between two percentiles of its histogram",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwwb, "uwwb", GST_RANK_NONE, UW_TYPE_WB);
