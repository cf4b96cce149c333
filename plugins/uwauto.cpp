/* uwauto: the enhancement chosen per frame from what the detector downstream finds.
 * An online choice among the real-time luma enhancers (uwar::enhance::AutoChooser: one
 * incumbent, a small share of probe frames compared with their neighbours, switch on a
 * sustained gain) and, on the frames after a detector reported candidates it could not
 * decode, a local contrast stretch of the regions around them so that the detector retries
 * there (uwar::enhance::stretch_regions). Steered by the upstream "uw-marker-quads" event,
 * matched by frame number. In place on the luma, passthrough on frames where it does
 * nothing. See docs/uwauto.md. */
#include <sstream>

#include "plugin.h"
#include "uwsettings.h"
#include "uwyenhancer.h"
#include "uwar/enhance/auto.hpp"
#include "uwar/uwarmeta.h"

GST_DEBUG_CATEGORY_STATIC(uw_auto_debug);
#define GST_CAT_DEFAULT uw_auto_debug

#define DEFAULT_ARMS "none,clahe2,clahe4,deblur1,deblur4,wb,mbwb"
#define DEFAULT_INITIAL "none"
#define DEFAULT_PROBE_SHARE 0.05
/* Off: the detectors' own retry (retry-rejected) reads the rejected candidates on a stretched
 * patch without touching the frame; stretching the frame's regions moved the corners of the
 * markers beside them (docs/uwauto.md: 350 against 374 true markers on a still scene). */
#define DEFAULT_RETRY_REGIONS FALSE
#define DEFAULT_REGION_MARGIN 0.3
#define DEFAULT_MAX_REGIONS 16
#define DEFAULT_POST_MESSAGES FALSE
/* On: a probe frame keeps the incumbent's enhancement around the markers it found, so that
 * exploring costs (almost) no marker found (docs/uwauto.md). */
#define DEFAULT_PROTECT_FOUND FALSE
#define PROTECT_GROW 0.25

namespace {
struct Settings {
  std::string arms = DEFAULT_ARMS, initial = DEFAULT_INITIAL;
  double probe_share = DEFAULT_PROBE_SHARE;
  bool retry_regions = DEFAULT_RETRY_REGIONS;
  double region_margin = DEFAULT_REGION_MARGIN;
  int max_regions = DEFAULT_MAX_REGIONS;
  bool post_messages = DEFAULT_POST_MESSAGES;
  bool protect_found = DEFAULT_PROTECT_FOUND;
  std::string choice = DEFAULT_INITIAL; /* read-only: the last frame's enhancement */
};
enum : unsigned { kChooser = 1 }; /* settings that rebuild the chooser */

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>{
      uw::in_group(kChooser, uw::string("arms", "Arms",
          "Comma-separated enhancements to choose among: none, clahe2, clahe4 (CLAHE clip limit 2, "
          "4), deblur1, deblur4 (unsharp mask weight 1, 4), wb (colour white balance 3/97, as uwwb), "
          "mbwb (colour marker-based white balance 3/97 over the last markers, as uwmbwb), stretch "
          "(luma percentile stretch 2/98), mbstretch (the same over the last markers, 3/97). "
          "Checked at start; a change while playing restarts the learning",
          &Settings::arms, rw)),
      uw::in_group(kChooser, uw::string("initial", "Initial",
          "The enhancement used until a probe shows a better one; one of arms (none, or the first of arms "
          "when they leave none out)", &Settings::initial, rw)),
      uw::in_group(kChooser, uw::number("probe-share", "Probe share",
          "Share of frames that try another enhancement than the current choice (0: never "
          "change; unless 0, the first 90 frames probe at least 0.15 of the time, and 0.4 while the "
          "current choice finds no marker or lost much of its usual count)",
          &Settings::probe_share, 0.0, 0.5, rw)),
      uw::boolean("retry-regions", "Retry regions",
          "Stretch the contrast of the regions around the candidates the detector rejected in "
          "the previous frame, from each region's own histogram (1/99 percentiles)",
          &Settings::retry_regions, rw),
      uw::number("region-margin", "Region margin",
          "Growth of each rejected quad's bounding box on every side, as a fraction of its size",
          &Settings::region_margin, 0.0, 2.0, rw),
      uw::number("max-regions", "Max regions",
          "Most regions stretched per frame (they also cover at most a quarter of the frame)",
          &Settings::max_regions, 0, 256, rw),
      uw::boolean("protect-found", "Protect found",
          "A frame that tries another enhancement keeps the current choice's around the markers "
          "of the last report (their boxes grown by a quarter of their size): trying cannot lose "
          "the markers already found",
          &Settings::protect_found, rw),
      uw::boolean("post-messages", "Post messages",
          "Post a 'uw-auto' element message per frame: frame, timestamp, choice, incumbent, "
          "probe, retry-quads", &Settings::post_messages, rw),
      uw::string("choice", "Choice", "The enhancement used on the last frame (read-only)", &Settings::choice,
          (GParamFlags) (G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)),
  };
  return t;
}
/* What the detector last reported (under the object lock). */
struct Report {
  guint64 frame = 0;
  bool valid = false;
  std::vector<float> quads, rejected;
  int width = 0, height = 0;
  /* The markers of the last report on a frame the incumbent enhanced (what a probe protects). */
  guint64 kept_frame = 0;
  bool kept_valid = false;
  std::vector<float> kept;
  int kept_width = 0, kept_height = 0;
};
/* This frame's decision (streaming thread). */
struct Frame {
  guint64 frame = 0;
  int arm = uwar::enhance::kAutoNone, incumbent = uwar::enhance::kAutoNone;
  bool probe = false, retry = false, post = false, protect = false, color = false;
  double margin = DEFAULT_REGION_MARGIN;
  int max_regions = DEFAULT_MAX_REGIONS;
  std::vector<float> quads, rejected, kept;
  int width = 0, height = 0, kept_width = 0, kept_height = 0;
  int regions = 0;
};
struct Private {
  uw::Settings<Settings> settings;     /* the properties, under the object lock */
  Settings cur;                        /* this frame's copy (object lock held in snapshot) */
  uwar::enhance::AutoChooser chooser;  /* under the object lock */
  uwar::enhance::MarkerTrust trust;    /* under the object lock */
  Report report;                       /* under the object lock */
  guint64 next_frame = 0;              /* under the object lock */
  /* The detector downstream (its reports' "detector"), under the object lock: behind one that
   * carries state from frame to frame the probes are blocks (see configure_locked). */
  std::string detector;
  std::string arms_in_force, initial_in_force; /* the last arms/initial configured, under the object lock */
  std::string refused;                 /* a change refused while playing, to warn of (object lock) */
  GArray *ids, *confidences, *quads, *rejected; /* src_event scratch (one event at a time) */
  Frame frame;                         /* streaming thread */
  uwar::enhance::AutoEnhancer enhancer;
};

/* "none,clahe2" -> bits; -1 on an unknown name. */
/* The arms' bit set (-1: an unknown name); *first: the first arm listed. */
long arms_from_list(const std::string &list, int *first) {
  unsigned bits = 0;
  *first = -1;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const size_t a = item.find_first_not_of(" \t"), b = item.find_last_not_of(" \t");
    if (a == std::string::npos) continue;
    const int arm = uwar::enhance::auto_arm_from_name(item.substr(a, b - a + 1));
    if (arm < 0) return -1;
    if (*first < 0) *first = arm;
    bits |= 1u << arm;
  }
  return bits;
}
}  // namespace

#define UW_TYPE_AUTO (uw_auto_get_type())
G_DECLARE_FINAL_TYPE(UwAuto, uw_auto, UW, AUTO, UwYEnhancer)
struct _UwAuto {
  UwYEnhancer parent;
  Private *p;
};
G_DEFINE_TYPE_WITH_CODE(UwAuto, uw_auto, UW_TYPE_Y_ENHANCER,
    GST_DEBUG_CATEGORY_INIT(uw_auto_debug, "uwauto", 0, "uwar automatic enhancement choice"));

static void uw_auto_init(UwAuto *self) {
  self->p = new Private();
  Private *p = self->p;
  p->ids = g_array_new(FALSE, FALSE, sizeof(gint));
  p->confidences = g_array_new(FALSE, FALSE, sizeof(gfloat));
  p->quads = g_array_new(FALSE, FALSE, sizeof(gfloat));
  p->rejected = g_array_new(FALSE, FALSE, sizeof(gfloat));
  /* Frames are matched with the detector's reports by number: none may be dropped here. */
  gst_base_transform_set_qos_enabled(GST_BASE_TRANSFORM(self), FALSE);
}

static void uw_auto_finalize(GObject *object) {
  Private *p = UW_AUTO(object)->p;
  g_array_unref(p->ids);
  g_array_unref(p->confidences);
  g_array_unref(p->quads);
  g_array_unref(p->rejected);
  delete p;
  G_OBJECT_CLASS(uw_auto_parent_class)->finalize(object);
}

/* Object lock held. Rebuilds the chooser from the settings; FALSE with *error on a bad value. */
static gboolean configure_locked(Private *p, std::string *error) {
  const Settings &s = p->cur;
  int first = -1;
  const long bits = arms_from_list(s.arms, &first);
  int initial = uwar::enhance::auto_arm_from_name(s.initial);
  if (bits <= 0) {
    *error = "arms '" + s.arms + "' is not a comma-separated list of none, clahe2, clahe4, "
             "deblur1, deblur4, wb, mbwb, stretch, mbstretch";
    return FALSE;
  }
  /* The default initial, none, left out of arms: the first arm listed starts. */
  if (s.initial == DEFAULT_INITIAL && !((bits >> initial) & 1)) initial = first;
  if (initial < 0 || !((bits >> initial) & 1)) {
    *error = "initial '" + s.initial + "' is not one of the arms '" + s.arms + "'";
    return FALSE;
  }
  uwar::enhance::AutoChooser::Config c;
  if (p->detector == "uwaruco") {
    /* uwaruco carries its threshold mask from frame to frame: a one-frame probe's
     * enhancement set the next frame's thresholds, and that incumbent frame lost markers
     * (env2: 1,020 true markers with one-frame probes against 1,068 with these blocks, which
     * the replay, blind to that state, put at 1,057 and 1,053). A probe is then 3 frames, the
     * first not compared, the first one back not compared either (session 9's chooser). */
    c.probe_frames = 3;
    c.settle = 1;
    c.decay = 0.75;
    c.min_weight = 1.5;
  }
  c.arms = (unsigned) bits;
  c.initial = initial;
  c.probe_share = s.probe_share;
  c.warmup_share = std::max(s.probe_share, c.warmup_share);
  c.early_share = std::max(s.probe_share, c.early_share);
  if (s.probe_share <= 0) c.warmup_share = c.early_share = 0;
  p->chooser.configure(c);
  p->arms_in_force = s.arms;
  p->initial_in_force = s.initial;
  p->trust.reset();
  p->report.valid = false;
  p->report.kept_valid = false;
  return TRUE;
}

static gboolean uw_auto_start(GstBaseTransform *trans) {
  UwAuto *self = UW_AUTO(trans);
  Private *p = self->p;
  std::string error;
  GST_OBJECT_LOCK(self);
  p->next_frame = 0;
  p->detector.clear();  /* the first report of this run names it */
  p->settings.copy_locked(p->cur);
  const gboolean ok = configure_locked(p, &error);
  GST_OBJECT_UNLOCK(self);
  if (!ok) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", error.c_str()), ("%s cannot start", GST_OBJECT_NAME(self)));
    return FALSE;
  }
  return TRUE;
}

/* Object lock held (UwYEnhancer's before_transform): this frame's decision. */
static gboolean uw_auto_snapshot(UwYEnhancer *base) {
  UwAuto *self = UW_AUTO(base);
  Private *p = self->p;
  Frame &f = p->frame;
  if (p->settings.copy_locked(p->cur) & kChooser) {
    std::string error;
    if (!configure_locked(p, &error)) {
      /* Refused: the properties read back what is in force again (warning outside the lock). */
      p->cur.arms = p->settings.value.arms = p->arms_in_force;
      p->cur.initial = p->settings.value.initial = p->initial_in_force;
      p->refused = error + ": keeping arms '" + p->arms_in_force + "', initial '" + p->initial_in_force + "'";
    }
  }
  f.frame = p->next_frame++;
  f.arm = p->chooser.choose(f.frame);
  f.incumbent = p->chooser.incumbent();
  f.probe = f.arm != f.incumbent;
  f.post = p->cur.post_messages;
  f.margin = p->cur.region_margin;
  f.max_regions = p->cur.max_regions;
  /* The last report steers this frame when it is recent (the detector is a frame or a few
   * behind; an old one describes another scene). */
  const bool recent = p->report.valid && p->report.frame + 3 >= f.frame;
  f.quads.assign(p->report.quads.begin(), recent ? p->report.quads.end() : p->report.quads.begin());
  /* A colour arm's frame gets no region stretch (it is on the luma): retry-regions is for
   * the luma arms' frames. */
  f.color = uwar::enhance::auto_arm_is_color(f.arm);
  f.retry = !f.color && recent && p->cur.retry_regions && f.max_regions > 0 && !p->report.rejected.empty();
  f.rejected.assign(p->report.rejected.begin(), f.retry ? p->report.rejected.end() : p->report.rejected.begin());
  f.width = p->report.width;
  f.height = p->report.height;
  f.regions = 0;
  /* The incumbent's last markers, unless older than a probe block and its settling allow. */
  const bool kept_recent = p->report.kept_valid && p->report.kept_frame + 8 >= f.frame;
  f.kept.assign(p->report.kept.begin(), kept_recent ? p->report.kept.end() : p->report.kept.begin());
  f.kept_width = p->report.kept_width;
  f.kept_height = p->report.kept_height;
  /* Protection copies luma boxes: only between two luma arms. */
  f.protect = f.probe && p->cur.protect_found && !f.kept.empty() && !f.color &&
              !uwar::enhance::auto_arm_is_color(f.incumbent);
  p->settings.value.choice = uwar::enhance::auto_arm_name(f.arm); /* short: no allocation */
  return f.arm == uwar::enhance::kAutoNone && !f.retry && !(f.protect && f.incumbent != uwar::enhance::kAutoNone);
}

static gboolean uw_auto_process(UwYEnhancer *base, cv::Mat &y, std::string *) {
  Private *p = UW_AUTO(base)->p;
  Frame &f = p->frame;
  if (f.protect)
    p->enhancer.apply_protected(y, f.arm, f.incumbent, f.kept, f.kept_width, f.kept_height, PROTECT_GROW);
  else
    p->enhancer.apply(y, f.arm, f.quads, f.width, f.height);
  if (f.retry)
    f.regions = uwar::enhance::stretch_regions(y, f.rejected, f.width, f.height, f.margin, 1.0, 99.0,
                                               f.max_regions, 0.25);
  return TRUE;
}

/* The colour arms (wb, mbwb): the frame as packed RGB, through the colour enhancers' own
 * conversion (UwYEnhancer's process_color, UwRgbFrame). */
static gboolean uw_auto_needs_color(UwYEnhancer *base) { return UW_AUTO(base)->p->frame.color; }

static gboolean uw_auto_process_color(UwYEnhancer *base, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                                      std::string *) {
  Private *p = UW_AUTO(base)->p;
  const Frame &f = p->frame;
  p->enhancer.apply_color(image, layout, f.arm, f.quads, f.width, f.height);
  return TRUE;
}

static GstBaseTransformClass *y_enhancer_class() {
  return GST_BASE_TRANSFORM_CLASS(uw_auto_parent_class);
}

/* After the base's before_transform (snapshot, passthrough switch): report the choice. Runs
 * before the frame is processed, so regions are those planned (rejected quads), not done. */
static void uw_auto_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  UwAuto *self = UW_AUTO(trans);
  y_enhancer_class()->before_transform(trans, buf);
  GST_OBJECT_LOCK(self);
  std::string refused;
  refused.swap(self->p->refused);
  GST_OBJECT_UNLOCK(self);
  if (!refused.empty())
    GST_ELEMENT_WARNING(self, RESOURCE, SETTINGS, ("%s", refused.c_str()), ("set while playing: refused"));
  const Frame &f = self->p->frame;
  GST_DEBUG_OBJECT(self, "frame %" G_GUINT64_FORMAT ": %s%s (incumbent %s), %u rejected quads to retry",
                   f.frame, uwar::enhance::auto_arm_name(f.arm), f.probe ? " probe" : "",
                   uwar::enhance::auto_arm_name(f.incumbent), (guint) (f.rejected.size() / 8));
  if (f.post) {
    GstStructure *s = gst_structure_new("uw-auto", "frame", G_TYPE_UINT64, f.frame,
        "timestamp", G_TYPE_UINT64, (guint64) GST_BUFFER_PTS(buf),
        "choice", G_TYPE_STRING, uwar::enhance::auto_arm_name(f.arm),
        "incumbent", G_TYPE_STRING, uwar::enhance::auto_arm_name(f.incumbent),
        "probe", G_TYPE_BOOLEAN, (gboolean) f.probe,
        "retry-quads", G_TYPE_INT, (gint) (f.rejected.size() / 8), NULL);
    gst_element_post_message(GST_ELEMENT(self), gst_message_new_element(GST_OBJECT(self), s));
  }
}

/* The detector's report for one frame: the reward of the arm used on it, and the quads that
 * steer the next frame. */
static gboolean uw_auto_src_event(GstBaseTransform *trans, GstEvent *event) {
  UwAuto *self = UW_AUTO(trans);
  Private *p = self->p;
  gint w = 0, h = 0;
  guint64 frame = 0;
  if (GST_EVENT_TYPE(event) == GST_EVENT_CUSTOM_UPSTREAM &&
      uw_marker_quads_event_parse(event, &w, &h, p->quads) &&
      uw_marker_quads_event_parse_details(event, &frame, p->ids, p->confidences, p->rejected)) {
    if (w > 0 && h > 0) {
      const gchar *det = gst_structure_get_string(gst_event_get_structure(event), "detector");
      GST_OBJECT_LOCK(self);
      bool other = false;
      if (det && p->detector.empty()) {
        /* The detector downstream (the stream's first report: the nearest one): the probes
         * that fit it. */
        p->detector = det;
        std::string error;
        if (!configure_locked(p, &error)) GST_WARNING_OBJECT(self, "%s", error.c_str());
        GST_DEBUG_OBJECT(self, "detector %s downstream", det);
      } else if (det) {
        /* Another reporter further down (uwtrack behind the detector, whose report the
         * detector passes on): a second feedback for the same frame, and each change of name
         * reconfigured (reset) the chooser, twice a frame. Only the first one steers. */
        other = p->detector != det;
      }
      GST_OBJECT_UNLOCK(self);
      if (other) {
        GST_LOG_OBJECT(self, "report of %s not used: %s steers", det, p->detector.c_str());
        return y_enhancer_class()->src_event(trans, event);
      }
      /* A detector that predates the ids field: count its quads. */
      const int n = (int) (p->quads->len / 8);
      const gfloat *q = reinterpret_cast<const gfloat *>(p->quads->data);
      const gfloat *r = reinterpret_cast<const gfloat *>(p->rejected->data);
      GST_OBJECT_LOCK(self);
      const double reward = p->ids->len == (guint) n
          ? p->trust.score(frame, reinterpret_cast<const int *>(p->ids->data), n) : (double) n;
      p->chooser.feedback(frame, reward);
      Report &rep = p->report;
      rep.frame = frame;
      rep.valid = true;
      rep.width = w;
      rep.height = h;
      rep.quads.assign(q, q + p->quads->len);
      rep.rejected.assign(r, r + p->rejected->len);
      if (p->chooser.by_incumbent(frame) && (!rep.kept_valid || frame >= rep.kept_frame)) {
        rep.kept_frame = frame;
        rep.kept_valid = true;
        rep.kept.assign(q, q + p->quads->len);
        rep.kept_width = w;
        rep.kept_height = h;
      }
      GST_OBJECT_UNLOCK(self);
      GST_LOG_OBJECT(self, "frame %" G_GUINT64_FORMAT ": %d markers (reward %.2f), %u rejected", frame, n,
                     reward, p->rejected->len / 8);
    }
  }
  return y_enhancer_class()->src_event(trans, event);
}

static gboolean uw_auto_sink_event(GstBaseTransform *trans, GstEvent *event) {
  switch (GST_EVENT_TYPE(event)) {
    case GST_EVENT_FLUSH_STOP:
    case GST_EVENT_STREAM_START: {
      /* Frame numbers restart with the detector's: forget the reports and the pending probes
       * (what was learnt about the water goes with them). */
      UwAuto *self = UW_AUTO(trans);
      std::string error;
      GST_OBJECT_LOCK(self);
      self->p->next_frame = 0;
      if (!configure_locked(self->p, &error)) GST_WARNING_OBJECT(self, "%s", error.c_str());
      GST_OBJECT_UNLOCK(self);
      break;
    }
    default: break;
  }
  return y_enhancer_class()->sink_event(trans, event);
}

static void uw_auto_class_init(UwAutoClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  gobject_class->finalize = uw_auto_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &UW_AUTO(o)->p->settings; });
  UW_Y_ENHANCER_CLASS(klass)->snapshot = uw_auto_snapshot;
  UW_Y_ENHANCER_CLASS(klass)->process = uw_auto_process;
  UW_Y_ENHANCER_CLASS(klass)->needs_color = uw_auto_needs_color;
  UW_Y_ENHANCER_CLASS(klass)->process_color = uw_auto_process_color;
  trans_class->start = GST_DEBUG_FUNCPTR(uw_auto_start);
  trans_class->before_transform = GST_DEBUG_FUNCPTR(uw_auto_before_transform);
  trans_class->src_event = GST_DEBUG_FUNCPTR(uw_auto_src_event);
  trans_class->sink_event = GST_DEBUG_FUNCPTR(uw_auto_sink_event);

  gst_element_class_set_static_metadata(GST_ELEMENT_CLASS(klass), "Automatic enhancement choice",
      "Filter/Effect/Video",
      "Chooses the enhancement (luma or colour) per frame and per region from what the detector downstream finds",
      "uwar developers");
}

GST_ELEMENT_REGISTER_DEFINE(uwauto, "uwauto", GST_RANK_NONE, UW_TYPE_AUTO);
