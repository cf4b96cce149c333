/* uwfusion: multi-scale fusion enhancement (Ancuti et al., CVPR 2012): a white-balanced
 * and a denoised, contrast-equalised version of the frame blended through Laplacian
 * pyramids with contrast/saliency/exposedness weights. Algorithm:
 * uwar::enhance::FusionEnhancer (lib/core). */
#include "plugin.h"
#include "uwsettings.h"
#include "uwcolorenhancer.h"
#include "uwar/enhance/fusion.hpp"
#include "uwar/imgproc/packed_bgr.hpp"

namespace {
using Settings = uwar::enhance::FusionParams; /* the defaults are the library's */
const uw::Table<Settings> &table() {
  const GParamFlags rw = UW_ENHANCER_PARAM_FLAGS;
  static const auto &t = *new uw::Table<Settings>{
      uw::number("levels", "Pyramid levels",
          "Laplacian pyramid levels of the blend, including the full-size one; fewer are used "
          "when the coarsest level would be under 8 pixels", &Settings::levels, 1, 12, rw),
      uw::number("bilateral-sigma-color", "Bilateral colour sigma",
          "Colour sigma of the bilateral filter of input 2, in 8-bit grey levels", &Settings::bilateral_sigma_color,
          0.1, 255.0, rw),
      uw::number("bilateral-sigma-space", "Bilateral space sigma",
          "Spatial sigma of the bilateral filter of input 2, in pixels", &Settings::bilateral_sigma_space, 0.5, 10.0,
          rw),
      uw::number("bilateral-radius", "Bilateral radius",
          "Kernel radius of the bilateral filter in pixels; 0: round(bilateral-sigma-space). "
          "Cost grows with its square; OpenCV's own choice is round(1.5 sigma) (3 at the "
          "default sigma: 2.3x slower, the output differs by under 1 grey level on average, "
          "see docs/uwfusion.md)",
          &Settings::bilateral_radius, 0, 15, rw),
      uw::number("clahe-clip-limit", "CLAHE clip limit",
          "Contrast limit of the adaptive histogram equalization of input 2's luminance "
          "(OpenCV's clip limit)", &Settings::clahe_clip_limit, 0.1, 100.0, rw),
      uw::number("clahe-tiles", "CLAHE tiles", "The CLAHE grid is clahe-tiles x clahe-tiles", &Settings::clahe_tiles,
          1, 64, rw),
      uw::number("exposedness-sigma", "Exposedness sigma",
          "Width of the exposedness weight exp(-(L - 0.5)^2 / (2 sigma^2)), L in [0,1]", &Settings::exposedness_sigma,
          0.01, 2.0, rw),
  };
  return t;
}
struct Private {
  uw::Settings<uwar::enhance::FusionParams> settings; /* the properties, under the object lock */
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

static gboolean uw_fusion_snapshot(UwColorEnhancer *base) {
  Private *p = UW_FUSION(base)->p;
  p->settings.copy_locked(p->frame);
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
  gobject_class->finalize = uw_fusion_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_FUSION(o)->p->settings; });
  UwColorEnhancerClass *ce = UW_COLOR_ENHANCER_CLASS(klass);
  ce->snapshot = uw_fusion_snapshot;
  ce->process = uw_fusion_process;

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Underwater fusion enhancer",
      "Filter/Effect/Video",
      "Multi-scale fusion of a white-balanced and a contrast-enhanced version of the frame "
      "(Ancuti et al. 2012)",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwfusion, "uwfusion", GST_RANK_NONE, UW_TYPE_FUSION);
