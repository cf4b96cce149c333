/* uwmedian: median filter on the luma (the chapter's best: window 3).
 * Algorithm: uwar::enhance::median (lib/core). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

namespace {
struct Settings {
  int window = 3;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("window", "Window",
          "Side of the square median window in pixels; odd (an even value is refused at start "
          "with an error); 1 is the identity and makes the element passthrough",
          &Settings::window, 1, 255, UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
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

/* Why these settings cannot work, or "". */
static std::string problem(const Settings &s) {
  if (s.window % 2 == 0) return "window (" + std::to_string(s.window) + ") must be odd";
  return "";
}

static gboolean uw_median_check(UwYEnhancer *base, int, int, std::string *error) {
  *error = problem(UW_MEDIAN(base)->p->settings.value);
  return error->empty();
}

static gboolean uw_median_snapshot(UwYEnhancer *base) {
  Private *p = UW_MEDIAN(base)->p;
  p->settings.copy_locked(p->frame);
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
  gobject_class->finalize = uw_median_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_MEDIAN(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_median_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_median_process;
  UW_Y_ENHANCER_CLASS(klass)->check = uw_median_check;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Median filter",
      "Filter/Effect/Video", "Median filtering of the luma, in place", "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwmedian, "uwmedian", GST_RANK_NONE, UW_TYPE_MEDIAN);
