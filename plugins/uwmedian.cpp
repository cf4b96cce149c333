/* uwmedian: median filter on the luma (the chapter's best: window 3).
 * Algorithm: uwar::enhance::median (lib/core). */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

#define DEFAULT_WINDOW 3

enum { PROP_0, PROP_WINDOW };

namespace {
struct Settings {
  int window = DEFAULT_WINDOW;
};
struct Private {
  Settings settings; /* under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  cv::Mat scratch;
};
}  // namespace

#define UW_TYPE_MEDIAN (uw_median_get_type())
G_DECLARE_FINAL_TYPE(UwMedian, uw_median, UW, MEDIAN, UwYEnhancer)
struct _UwMedian {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwMedian, uw_median, UW_TYPE_Y_ENHANCER);

static void uw_median_init(UwMedian *self) { self->p = new Private(); }

static void uw_median_finalize(GObject *object) {
  delete UW_MEDIAN(object)->p;
  G_OBJECT_CLASS(uw_median_parent_class)->finalize(object);
}

static void uw_median_set_property(GObject *object, guint prop_id, const GValue *value,
                                   GParamSpec *pspec) {
  UwMedian *self = UW_MEDIAN(object);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_WINDOW) self->p->settings.window = g_value_get_int(value);
  else G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  GST_OBJECT_UNLOCK(self);
}

static void uw_median_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwMedian *self = UW_MEDIAN(object);
  GST_OBJECT_LOCK(self);
  if (prop_id == PROP_WINDOW) g_value_set_int(value, self->p->settings.window);
  else G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
  GST_OBJECT_UNLOCK(self);
}

/* Why these settings cannot work, or "". */
static std::string problem(const Settings &s) {
  if (s.window % 2 == 0) return "window (" + std::to_string(s.window) + ") must be odd";
  return "";
}

static gboolean uw_median_check(UwYEnhancer *base, int, int, std::string *error) {
  *error = problem(UW_MEDIAN(base)->p->settings);
  return error->empty();
}

static gboolean uw_median_snapshot(UwYEnhancer *base) {
  Private *p = UW_MEDIAN(base)->p;
  p->frame = p->settings;
  return p->frame.window == 1;
}

static gboolean uw_median_process(UwYEnhancer *base, cv::Mat &y, std::string *error) {
  Private *p = UW_MEDIAN(base)->p;
  *error = problem(p->frame);  /* changed while playing */
  if (!error->empty()) return FALSE;
  uwar::enhance::median(y, p->frame.window, p->scratch);
  return TRUE;
}

static void uw_median_class_init(UwMedianClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_median_set_property;
  gobject_class->get_property = uw_median_get_property;
  gobject_class->finalize = uw_median_finalize;
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_median_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_median_process;
  UW_Y_ENHANCER_CLASS(klass)->check = uw_median_check;

  g_object_class_install_property(gobject_class, PROP_WINDOW,
      g_param_spec_int("window", "Window",
          "Side of the square median window in pixels; odd (an even value is refused at start "
          "with an error); 1 is the identity and makes the element passthrough",
          1, 255, DEFAULT_WINDOW, UW_ENHANCER_PARAM_FLAGS));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Median filter",
      "Filter/Effect/Video", "Median filtering of the luma, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwmedian, "uwmedian", GST_RANK_NONE, UW_TYPE_MEDIAN);
