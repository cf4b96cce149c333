/* uwmbwb: marker-based underwater white balancing (MBUWWB, Cejka et al., GCH 2018).
 * The percentile stretch of uwwb, with the histograms taken only over the part of the
 * frame that holds markers: the quads the detector downstream reported for the
 * previous frame ("uw-marker-quads" upstream event), grown by `margin`. With no marker
 * known it falls back to the whole frame, or holds its last gains. See docs/uwmbwb.md.
 * Algorithm: uwar::enhance (white_balance.hpp). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/uwarmeta.h"

GST_DEBUG_CATEGORY_STATIC(uw_mbwb_debug);
#define GST_CAT_DEFAULT uw_mbwb_debug

typedef enum { UW_MBWB_FALLBACK_WHOLE_IMAGE, UW_MBWB_FALLBACK_HOLD } UwMbwbFallback;

namespace {
struct Settings {
  double black = 3.0, white = 97.0, margin = 0.1;
  UwMbwbFallback fallback = UW_MBWB_FALLBACK_WHOLE_IMAGE;
};
/* The latest quads from downstream (any thread writes them, under the object lock). */
struct Quads {
  std::vector<float> xy;  /* 8 per marker */
  int width = 0, height = 0;
};
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  Quads quads;       /* under the object lock */
  /* streaming thread */
  Settings frame;
  Quads frame_quads;
  uwar::enhance::RgbHistograms hist;
  uwar::enhance::RgbStretch last;
  bool have_last = false;
  cv::Mat mask, lut;
};
}  // namespace

#define UW_TYPE_MBWB (uw_mbwb_get_type())
G_DECLARE_FINAL_TYPE(UwMbwb, uw_mbwb, UW, MBWB, UwColorEnhancer)
struct _UwMbwb {
  UwColorEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE_WITH_CODE(UwMbwb, uw_mbwb, UW_TYPE_COLOR_ENHANCER,
    GST_DEBUG_CATEGORY_INIT(uw_mbwb_debug, "uwmbwb", 0, "uwar marker-based white balance"));

static GType uw_mbwb_fallback_get_type() {
  static GType type = 0;
  static const GEnumValue values[] = {
      {UW_MBWB_FALLBACK_WHOLE_IMAGE, "Stretch by the whole frame's histograms", "whole-image"},
      {UW_MBWB_FALLBACK_HOLD, "Keep the gains of the last frame (whole frame until there are any)",
       "hold"},
      {0, NULL, NULL}};
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static("UwMbwbFallback", values));
  return type;
}

static const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("black-percentile", "Black percentile",
          "Percentile of each channel's histogram (over the marker region) mapped to 0 (the "
          "chapter uses 0, 2, 3); must be below white-percentile", &Settings::black, 0.0, 100.0,
          UW_ENHANCER_PARAM_FLAGS),
      uw::number("white-percentile", "White percentile",
          "Percentile of each channel's histogram (over the marker region) mapped to 255 (the "
          "chapter uses 100, 98, 97)", &Settings::white, 0.0, 100.0, UW_ENHANCER_PARAM_FLAGS),
      uw::number("margin", "Margin",
          "Growth of each marker quad, as a fraction of the marker's size: every side moves "
          "outwards by margin x size (0: the quad itself)", &Settings::margin, 0.0, 2.0, UW_ENHANCER_PARAM_FLAGS),
      uw::enumeration("fallback", "Fallback", "What to do on frames with no marker known from the previous frame",
          &Settings::fallback, uw_mbwb_fallback_get_type, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}

static void uw_mbwb_init(UwMbwb *self) { self->p = new Private(); }

static void uw_mbwb_finalize(GObject *object) {
  delete UW_MBWB(object)->p;
  G_OBJECT_CLASS(uw_mbwb_parent_class)->finalize(object);
}

static gboolean uw_mbwb_check(UwColorEnhancer *base, int, int, std::string *error) {
  const Settings &s = UW_MBWB(base)->p->settings.value;
  *error = uwar::enhance::percentile_problem(s.black, s.white);
  return error->empty();
}

static gboolean uw_mbwb_snapshot(UwColorEnhancer *base) {
  Private *p = UW_MBWB(base)->p;
  p->settings.copy_locked(p->frame);
  p->frame_quads.xy.assign(p->quads.xy.begin(), p->quads.xy.end());  /* no allocation once grown */
  p->frame_quads.width = p->quads.width;
  p->frame_quads.height = p->quads.height;
  return FALSE;
}

static void uw_mbwb_reset(UwColorEnhancer *base) {
  UwMbwb *self = UW_MBWB(base);
  GST_OBJECT_LOCK(self);
  self->p->quads.xy.clear();
  GST_OBJECT_UNLOCK(self);
  self->p->frame_quads.xy.clear();
  self->p->have_last = false;
}

static gboolean uw_mbwb_process(UwColorEnhancer *base, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                                std::string *error) {
  UwMbwb *self = UW_MBWB(base);
  Private *p = self->p;
  const Settings &s = p->frame;
  *error = uwar::enhance::percentile_problem(s.black, s.white);  /* changed while playing */
  if (!error->empty()) return FALSE;
  uwar::enhance::RgbStretch stretch;
  const bool from_markers = uwar::enhance::marker_stretch(image, layout, p->frame_quads.xy, p->frame_quads.width,
      p->frame_quads.height, s.margin, s.black, s.white, p->hist, p->mask, &stretch);
  if (!from_markers && s.fallback == UW_MBWB_FALLBACK_HOLD && p->have_last) {
    stretch = p->last;
  } else if (!from_markers) {
    uwar::enhance::rgb_histograms(image, layout, p->hist);
    stretch = uwar::enhance::percentile_stretch(p->hist, s.black, s.white);
  }
  GST_LOG_OBJECT(self, "%s: R %d..%d G %d..%d B %d..%d", from_markers ? "markers" : "fallback",
                 stretch.low[0], stretch.high[0], stretch.low[1], stretch.high[1], stretch.low[2],
                 stretch.high[2]);
  p->last = stretch;
  p->have_last = true;
  uwar::enhance::stretch_lut(stretch, layout, p->lut);
  uwar::enhance::apply_lut(image, p->lut);
  return TRUE;
}

/* The detector downstream reports its quads once per frame; they steer the next frame. */
static gboolean uw_mbwb_src_event(GstBaseTransform *trans, GstEvent *event) {
  UwMbwb *self = UW_MBWB(trans);
  gint w = 0, h = 0;
  GArray *quads = g_array_new(FALSE, FALSE, sizeof(gfloat));
  if (uw_marker_quads_event_parse(event, &w, &h, quads)) {
    if (w > 0 && h > 0) {
      const gfloat *q = reinterpret_cast<const gfloat *>(quads->data);
      GST_OBJECT_LOCK(self);
      self->p->quads.xy.assign(q, q + quads->len);
      self->p->quads.width = w;
      self->p->quads.height = h;
      GST_OBJECT_UNLOCK(self);
    } else {
      GST_WARNING_OBJECT(self, "ignoring a quads event with frame size %dx%d", w, h);
    }
  }
  g_array_unref(quads);
  return GST_BASE_TRANSFORM_CLASS(uw_mbwb_parent_class)->src_event(trans, event);
}

static void uw_mbwb_class_init(UwMbwbClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_mbwb_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_MBWB(o)->p->settings; });
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_mbwb_snapshot;
  ce->process = uw_mbwb_process;
  ce->check = uw_mbwb_check;
  ce->reset = uw_mbwb_reset;
  GST_BASE_TRANSFORM_CLASS(klass)->src_event = GST_DEBUG_FUNCPTR(uw_mbwb_src_event);

  gst_type_mark_as_plugin_api(uw_mbwb_fallback_get_type(), (GstPluginAPIFlags) 0);
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Marker-based white balance",
      "Filter/Effect/Video",
      "Percentile white balance over the markers a downstream detector found (MBUWWB)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwmbwb, "uwmbwb", GST_RANK_NONE, UW_TYPE_MBWB);
