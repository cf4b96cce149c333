/* uwfusion: multi-scale fusion enhancement (Ancuti et al., CVPR 2012): a white-balanced
 * and a denoised, contrast-equalised version of the frame blended through Laplacian
 * pyramids with contrast/saliency/exposedness weights. Algorithm:
 * uwar::enhance::FusionEnhancer (lib/core). */
#include "plugin.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/fusion.hpp"
#include "uwar/imgproc/packed_bgr.hpp"

enum {
  PROP_0,
  PROP_LEVELS,
  PROP_BILATERAL_SIGMA_COLOR,
  PROP_BILATERAL_SIGMA_SPACE,
  PROP_BILATERAL_RADIUS,
  PROP_CLAHE_CLIP_LIMIT,
  PROP_CLAHE_TILES,
  PROP_EXPOSEDNESS_SIGMA,
};

namespace {
struct Private {
  uwar::enhance::FusionParams settings; /* under the object lock; defaults are the lib's */
  uwar::enhance::FusionParams frame;    /* this frame's copy, streaming thread */
  uwar::enhance::FusionEnhancer fusion;
  cv::Mat bgr_in, bgr_out;
};
}  // namespace

#define UW_TYPE_FUSION (uw_fusion_get_type())
G_DECLARE_FINAL_TYPE(UwFusion, uw_fusion, UW, FUSION, UwColorEnhancer)
struct _UwFusion {
  UwColorEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE(UwFusion, uw_fusion, UW_TYPE_COLOR_ENHANCER);

static void uw_fusion_init(UwFusion *self) { self->p = new Private(); }

static void uw_fusion_finalize(GObject *object) {
  delete UW_FUSION(object)->p;
  G_OBJECT_CLASS(uw_fusion_parent_class)->finalize(object);
}

static void uw_fusion_set_property(GObject *object, guint prop_id, const GValue *value,
                                   GParamSpec *pspec) {
  UwFusion *self = UW_FUSION(object);
  uwar::enhance::FusionParams &s = self->p->settings;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_LEVELS: s.levels = g_value_get_int(value); break;
    case PROP_BILATERAL_SIGMA_COLOR: s.bilateral_sigma_color = g_value_get_double(value); break;
    case PROP_BILATERAL_SIGMA_SPACE: s.bilateral_sigma_space = g_value_get_double(value); break;
    case PROP_BILATERAL_RADIUS: s.bilateral_radius = g_value_get_int(value); break;
    case PROP_CLAHE_CLIP_LIMIT: s.clahe_clip_limit = g_value_get_double(value); break;
    case PROP_CLAHE_TILES: s.clahe_tiles = g_value_get_int(value); break;
    case PROP_EXPOSEDNESS_SIGMA: s.exposedness_sigma = g_value_get_double(value); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void uw_fusion_get_property(GObject *object, guint prop_id, GValue *value, GParamSpec *pspec) {
  UwFusion *self = UW_FUSION(object);
  const uwar::enhance::FusionParams &s = self->p->settings;
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
    case PROP_LEVELS: g_value_set_int(value, s.levels); break;
    case PROP_BILATERAL_SIGMA_COLOR: g_value_set_double(value, s.bilateral_sigma_color); break;
    case PROP_BILATERAL_SIGMA_SPACE: g_value_set_double(value, s.bilateral_sigma_space); break;
    case PROP_BILATERAL_RADIUS: g_value_set_int(value, s.bilateral_radius); break;
    case PROP_CLAHE_CLIP_LIMIT: g_value_set_double(value, s.clahe_clip_limit); break;
    case PROP_CLAHE_TILES: g_value_set_int(value, s.clahe_tiles); break;
    case PROP_EXPOSEDNESS_SIGMA: g_value_set_double(value, s.exposedness_sigma); break;
    default: G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec); break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean uw_fusion_snapshot(UwColorEnhancer *base) {
  Private *p = UW_FUSION(base)->p;
  p->frame = p->settings;
  return FALSE;  /* white balance and CLAHE change every frame: never an identity */
}

static gboolean uw_fusion_process(UwColorEnhancer *base, cv::Mat &image,
                                  const uwar::imgproc::PackedLayout &layout, std::string *error) {
  Private *p = UW_FUSION(base)->p;
  const uwar::enhance::FusionParams &s = p->frame;
  if (s != p->fusion.params())
    p->fusion.set_params(s);
  // 3-byte BGR is read in place; other layouts are reordered into a reused scratch.
  const bool bgr = uwar::imgproc::is_bgr(layout);
  if (!bgr) uwar::imgproc::packed_to_bgr(image, layout, p->bgr_in);
  p->fusion.apply(bgr ? image : p->bgr_in, p->bgr_out);
  uwar::imgproc::bgr_to_packed(p->bgr_out, layout, image);
  (void) error;
  return TRUE;
}

static void uw_fusion_class_init(UwFusionClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  gobject_class->set_property = uw_fusion_set_property;
  gobject_class->get_property = uw_fusion_get_property;
  gobject_class->finalize = uw_fusion_finalize;
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_fusion_snapshot;
  ce->process = uw_fusion_process;

  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_MUTABLE_PLAYING | GST_PARAM_CONTROLLABLE);
  const uwar::enhance::FusionParams d;
  g_object_class_install_property(gobject_class, PROP_LEVELS,
      g_param_spec_int("levels", "Pyramid levels",
          "Laplacian pyramid levels of the blend, including the full-size one; fewer are used "
          "when the coarsest level would be under 8 pixels", 1, 12, d.levels, rw));
  g_object_class_install_property(gobject_class, PROP_BILATERAL_SIGMA_COLOR,
      g_param_spec_double("bilateral-sigma-color", "Bilateral colour sigma",
          "Colour sigma of the bilateral filter of input 2, in 8-bit grey levels", 0.1, 255.0,
          d.bilateral_sigma_color, rw));
  g_object_class_install_property(gobject_class, PROP_BILATERAL_SIGMA_SPACE,
      g_param_spec_double("bilateral-sigma-space", "Bilateral space sigma",
          "Spatial sigma of the bilateral filter of input 2, in pixels", 0.5, 10.0,
          d.bilateral_sigma_space, rw));
  g_object_class_install_property(gobject_class, PROP_BILATERAL_RADIUS,
      g_param_spec_int("bilateral-radius", "Bilateral radius",
          "Kernel radius of the bilateral filter in pixels; 0: round(bilateral-sigma-space). "
          "Cost grows with its square; OpenCV's own choice is round(1.5 sigma) (3 at the "
          "default sigma: 2.3x slower, the output differs by under 1 grey level on average, "
          "see docs/uwfusion.md)",
          0, 15, d.bilateral_radius, rw));
  g_object_class_install_property(gobject_class, PROP_CLAHE_CLIP_LIMIT,
      g_param_spec_double("clahe-clip-limit", "CLAHE clip limit",
          "Contrast limit of the adaptive histogram equalization of input 2's luminance "
          "(OpenCV's clip limit)", 0.1, 100.0, d.clahe_clip_limit, rw));
  g_object_class_install_property(gobject_class, PROP_CLAHE_TILES,
      g_param_spec_int("clahe-tiles", "CLAHE tiles",
          "The CLAHE grid is clahe-tiles x clahe-tiles", 1, 64, d.clahe_tiles, rw));
  g_object_class_install_property(gobject_class, PROP_EXPOSEDNESS_SIGMA,
      g_param_spec_double("exposedness-sigma", "Exposedness sigma",
          "Width of the exposedness weight exp(-(L - 0.5)^2 / (2 sigma^2)), L in [0,1]", 0.01, 2.0,
          d.exposedness_sigma, rw));
  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Underwater fusion enhancer",
      "Filter/Effect/Video",
      "Multi-scale fusion of a white-balanced and a contrast-enhanced version of the frame "
      "(Ancuti et al. 2012)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwfusion, "uwfusion", GST_RANK_NONE, UW_TYPE_FUSION);
