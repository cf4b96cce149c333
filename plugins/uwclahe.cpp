/* uwclahe: contrast-limited adaptive histogram equalization of the luma (the chapter's
 * best: clip limit 2 on an 8x8 tile grid). Algorithm: uwar::imgproc::Clahe (lib/core). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

namespace {
struct Settings {
  double clip_limit = 2.0;
  int tiles_x = 8, tiles_y = 8;
};
const uw::Table<Settings> &table() {
  static const auto &t = *new uw::Table<Settings>{
      uw::number("clip-limit", "Clip limit",
          "Contrast limit: histogram bins are clipped at this multiple of the mean bin "
          "(the chapter uses 2, 4, 6); 0 is no limit (plain adaptive equalization)",
          &Settings::clip_limit, 0.0, 256.0, UW_ENHANCER_PARAM_FLAGS),
      uw::number("tiles-x", "Tiles across", "Columns of the tile grid", &Settings::tiles_x, 1, 256,
                 UW_ENHANCER_PARAM_FLAGS),
      uw::number("tiles-y", "Tiles down", "Rows of the tile grid", &Settings::tiles_y, 1, 256,
                 UW_ENHANCER_PARAM_FLAGS),
  };
  return t;
}
struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  Settings frame;    /* this frame's copy, streaming thread */
  uwar::imgproc::Clahe clahe;
};
}  // namespace

#define UW_TYPE_CLAHE (uw_clahe_get_type())
G_DECLARE_FINAL_TYPE(UwClahe, uw_clahe, UW, CLAHE, UwYEnhancer)
struct _UwClahe {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwClahe, uw_clahe, UW_TYPE_Y_ENHANCER);

static void uw_clahe_init(UwClahe *self) { self->p = new Private(); }

static void uw_clahe_finalize(GObject *object) {
  delete UW_CLAHE(object)->p;
  G_OBJECT_CLASS(uw_clahe_parent_class)->finalize(object);
}

/* Why these settings cannot work on a w x h frame (0 x 0: size unknown), or "". */
static std::string problem(const Settings &s, int w, int h) {
  if (w > 0 && (s.tiles_x > w || s.tiles_y > h))
    return "tile grid " + std::to_string(s.tiles_x) + "x" + std::to_string(s.tiles_y) +
           " is finer than the " + std::to_string(w) + "x" + std::to_string(h) + " frame";
  return "";
}

static gboolean uw_clahe_check(UwYEnhancer *base, int w, int h, std::string *error) {
  *error = problem(UW_CLAHE(base)->p->settings.value, w, h);
  return error->empty();
}

static gboolean uw_clahe_snapshot(UwYEnhancer *base) {
  Private *p = UW_CLAHE(base)->p;
  p->settings.copy_locked(p->frame);
  return FALSE;
}

static gboolean uw_clahe_process(UwYEnhancer *base, cv::Mat &y, std::string *error) {
  Private *p = UW_CLAHE(base)->p;
  *error = problem(p->frame, y.cols, y.rows);  /* changed while playing */
  if (!error->empty()) return FALSE;
  p->clahe.apply(y, p->frame.clip_limit, p->frame.tiles_x, p->frame.tiles_y);
  return TRUE;
}

static void uw_clahe_class_init(UwClaheClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->finalize = uw_clahe_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_CLAHE(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_clahe_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_clahe_process;
  UW_Y_ENHANCER_CLASS(klass)->check = uw_clahe_check;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "CLAHE",
      "Filter/Effect/Video", "Contrast-limited adaptive histogram equalization of the luma",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwclahe, "uwclahe", GST_RANK_NONE, UW_TYPE_CLAHE);
