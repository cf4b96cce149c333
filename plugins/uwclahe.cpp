/* uwclahe: contrast-limited adaptive histogram equalization of the luma (the chapter's
 * best: clip limit 2 on an 8x8 tile grid). Algorithm: uwar::imgproc::Clahe (lib/core). */
#include "plugin.h"
#include "uwyenhancer.h"
#include "uwar/enhance/filters.hpp"

#define DEFAULT_CLIP_LIMIT 2.0
#define DEFAULT_TILES 8

enum { PROP_0, PROP_CLIP_LIMIT, PROP_TILES_X, PROP_TILES_Y };

namespace {
struct Settings {
  double clip_limit = DEFAULT_CLIP_LIMIT;
  int tiles_x = DEFAULT_TILES, tiles_y = DEFAULT_TILES;
};
struct Private {
  Settings settings; /* under the object lock */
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

static void uw_clahe_set_property(GObject *object, guint prop_id, const GValue *value,
                                  GParamSpec *pspec) {
  UwClahe *self = UW_CLAHE(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_CLIP_LIMIT: self->p->settings.clip_limit = g_value_get_double(value); break;
    case PROP_TILES_X: self->p->settings.tiles_x = g_value_get_int(value); break;
    case PROP_TILES_Y: self->p->settings.tiles_y = g_value_get_int(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_clahe_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwClahe *self = UW_CLAHE(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_CLIP_LIMIT: g_value_set_double(value, self->p->settings.clip_limit); break;
    case PROP_TILES_X: g_value_set_int(value, self->p->settings.tiles_x); break;
    case PROP_TILES_Y: g_value_set_int(value, self->p->settings.tiles_y); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

/* Why these settings cannot work on a w x h frame (0 x 0: size unknown), or "". */
static std::string problem(const Settings &s, int w, int h) {
  if (w > 0 && (s.tiles_x > w || s.tiles_y > h))
    return "tile grid " + std::to_string(s.tiles_x) + "x" + std::to_string(s.tiles_y) +
           " is finer than the " + std::to_string(w) + "x" + std::to_string(h) + " frame";
  return "";
}

static gboolean uw_clahe_check(UwYEnhancer *base, int w, int h, std::string *error) {
  *error = problem(UW_CLAHE(base)->p->settings, w, h);
  return error->empty();
}

static gboolean uw_clahe_snapshot(UwYEnhancer *base) {
  Private *p = UW_CLAHE(base)->p;
  p->frame = p->settings;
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
  gobject_class->set_property = uw_clahe_set_property;
  gobject_class->get_property = uw_clahe_get_property;
  gobject_class->finalize = uw_clahe_finalize;
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_clahe_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_clahe_process;
  UW_Y_ENHANCER_CLASS(klass)->check = uw_clahe_check;

  g_object_class_install_property(gobject_class, PROP_CLIP_LIMIT,
      g_param_spec_double("clip-limit", "Clip limit",
          "Contrast limit: histogram bins are clipped at this multiple of the mean bin "
          "(the chapter uses 2, 4, 6); 0 is no limit (plain adaptive equalization)",
          0.0, 256.0, DEFAULT_CLIP_LIMIT, UW_ENHANCER_PARAM_FLAGS));
  g_object_class_install_property(gobject_class, PROP_TILES_X,
      g_param_spec_int("tiles-x", "Tiles across", "Columns of the tile grid", 1, 256, DEFAULT_TILES,
                       UW_ENHANCER_PARAM_FLAGS));
  g_object_class_install_property(gobject_class, PROP_TILES_Y,
      g_param_spec_int("tiles-y", "Tiles down", "Rows of the tile grid", 1, 256, DEFAULT_TILES,
                       UW_ENHANCER_PARAM_FLAGS));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "CLAHE",
      "Filter/Effect/Video", "Contrast-limited adaptive histogram equalization of the luma",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwclahe, "uwclahe", GST_RANK_NONE, UW_TYPE_CLAHE);
