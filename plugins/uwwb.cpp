/* uwwb: percentile white balancing (the chapter's "WB"). Per colour channel, the
 * black-th and white-th percentiles of the channel's histogram over the whole frame are
 * stretched to 0 and 255. Algorithm: uwar::enhance::white_balance (lib/core). */
#include "plugin.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/white_balance.hpp"

#define DEFAULT_BLACK 2.0
#define DEFAULT_WHITE 98.0

enum { PROP_0, PROP_BLACK, PROP_WHITE };

namespace {
struct Settings {
  double black = DEFAULT_BLACK, white = DEFAULT_WHITE;
};
struct Private {
  Settings settings; /* under the object lock */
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

static void uw_wb_set_property(GObject *object, guint prop_id, const GValue *value, GParamSpec *pspec) {
  UwWb *self = UW_WB(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_BLACK: self->p->settings.black = g_value_get_double(value); break;
    case PROP_WHITE: self->p->settings.white = g_value_get_double(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_wb_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwWb *self = UW_WB(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_BLACK: g_value_set_double(value, self->p->settings.black); break;
    case PROP_WHITE: g_value_set_double(value, self->p->settings.white); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_wb_check(UwColorEnhancer *base, int, int, std::string *error) {
  const Settings &s = UW_WB(base)->p->settings;
  *error = uwar::enhance::percentile_problem(s.black, s.white);
  return error->empty();
}

static gboolean uw_wb_snapshot(UwColorEnhancer *base) {
  UwWb *self = UW_WB(base);
  self->p->frame = self->p->settings;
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
  gobject_class->set_property = uw_wb_set_property;
  gobject_class->get_property = uw_wb_get_property;
  gobject_class->finalize = uw_wb_finalize;
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_wb_snapshot;
  ce->process = uw_wb_process;
  ce->check = uw_wb_check;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING | GST_PARAM_CONTROLLABLE);
  g_object_class_install_property(gobject_class, PROP_BLACK,
      g_param_spec_double("black-percentile", "Black percentile",
          "Percentile of each channel's histogram mapped to 0 (the chapter uses 0, 2, 3); must be "
          "below white-percentile", 0.0, 100.0, DEFAULT_BLACK, rw));
  g_object_class_install_property(gobject_class, PROP_WHITE,
      g_param_spec_double("white-percentile", "White percentile",
          "Percentile of each channel's histogram mapped to 255 (the chapter uses 100, 98, 97)",
          0.0, 100.0, DEFAULT_WHITE, rw));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Percentile white balance",
      "Filter/Effect/Video", "Stretches each colour channel between two percentiles of its histogram",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwwb, "uwwb", GST_RANK_NONE, UW_TYPE_WB);
