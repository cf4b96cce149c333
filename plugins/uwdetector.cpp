#include "uwdetector.h"

#include <algorithm>
#include <exception>

#include <gst/video/gstvideometa.h>

#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/detect/id_set.hpp"
#include "uwar/error.hpp"
#include "uwar/detect/quad_decoder.hpp"
#include "uwar/uwarmeta.h"
#include "uwcommon.h"
#include "uwsettings.h"

GST_DEBUG_CATEGORY_STATIC(uw_detector_debug);
#define GST_CAT_DEFAULT uw_detector_debug

#define DEFAULT_DICTIONARY "DICT_6X6_50"

namespace {

/* Settings groups: what a change rebuilds before the next frame. */
enum : unsigned { kBuild = 1, kIds = 2 };

struct State {
  std::unique_ptr<uwar::detect::MarkerDetector> detector;
  std::unique_ptr<uwar::detect::BoardRecovery> recovery; /* when a board is set */
  std::unique_ptr<uwar::detect::RejectedRetry> retry;    /* when retry-rejected is on */
  std::vector<uwar::Quad> still_rejected;                /* the rejected quads the retry left */
  std::string family;
  GQuark family_quark = 0;
  UwDetectorSettings built;  /* the common settings the detector was built with */
  std::string built_board, built_board_file;  /* and the board its recovery was built for */
  UwDetectorSettings retry_built;             /* the dictionary the retry reads */
  bool retry_wanted = false;  /* retry-rejected as the subclass last built with it */
  GstVideoInfo info;
  cv::Mat gray_scratch;
  uwar::Markers markers;
  uwar::detect::IdSet ids;  /* parsed from settings.ids */
  /* Index of the next buffer to arrive and of the one being detected: counted before the
   * base class's QoS check, so a dropped late frame keeps its number (truth files and
   * scoring match frames by it). */
  guint64 next_frame = 0, frame = 0;
};


/* The dictionary property's choices: nick = the name OpenCV/libapriltag use. */
const GEnumValue kDictionaries[] = {
    {0, "4x4 bits, 50 markers", "DICT_4X4_50"},
    {1, "4x4 bits, 100 markers", "DICT_4X4_100"},
    {2, "4x4 bits, 250 markers", "DICT_4X4_250"},
    {3, "4x4 bits, 1000 markers", "DICT_4X4_1000"},
    {4, "5x5 bits, 50 markers", "DICT_5X5_50"},
    {5, "5x5 bits, 100 markers", "DICT_5X5_100"},
    {6, "5x5 bits, 250 markers", "DICT_5X5_250"},
    {7, "5x5 bits, 1000 markers", "DICT_5X5_1000"},
    {8, "6x6 bits, 50 markers (the chapter's)", "DICT_6X6_50"},
    {9, "6x6 bits, 100 markers", "DICT_6X6_100"},
    {10, "6x6 bits, 250 markers", "DICT_6X6_250"},
    {11, "6x6 bits, 1000 markers", "DICT_6X6_1000"},
    {12, "7x7 bits, 50 markers", "DICT_7X7_50"},
    {13, "7x7 bits, 100 markers", "DICT_7X7_100"},
    {14, "7x7 bits, 250 markers", "DICT_7X7_250"},
    {15, "7x7 bits, 1000 markers", "DICT_7X7_1000"},
    {16, "The original ArUco dictionary (5x5, 1024 markers)", "DICT_ARUCO_ORIGINAL"},
    {17, "OpenCV's AprilTag 16h5", "DICT_APRILTAG_16h5"},
    {18, "OpenCV's AprilTag 25h9", "DICT_APRILTAG_25h9"},
    {19, "OpenCV's AprilTag 36h10", "DICT_APRILTAG_36h10"},
    {20, "OpenCV's AprilTag 36h11", "DICT_APRILTAG_36h11"},
    {21, "AprilTag family tag36h11 (apriltagdetect only)", "tag36h11"},
    {22, "AprilTag family tag25h9 (apriltagdetect only)", "tag25h9"},
    {23, "AprilTag family tag16h5 (apriltagdetect only)", "tag16h5"},
    {24, "AprilTag family tagStandard41h12 (apriltagdetect only)", "tagStandard41h12"},
    {25, "AprilTag family tagStandard52h13 (apriltagdetect only)", "tagStandard52h13"},
    {26, "AprilTag family tagCircle21h7 (apriltagdetect only)", "tagCircle21h7"},
    {27, "AprilTag family tagCircle49h12 (apriltagdetect only)", "tagCircle49h12"},
    {28, "AprilTag family tagCustom48h12 (apriltagdetect only)", "tagCustom48h12"},
    {0, NULL, NULL}};

GType uw_dictionary_get_type() {
  static GType type = 0;
  if (g_once_init_enter(&type)) g_once_init_leave(&type, g_enum_register_static("UwDictionary", kDictionaries));
  return type;
}

int dictionary_value(const std::string &nick) {
  for (const GEnumValue *v = kDictionaries; v->value_nick; v++)
    if (nick == v->value_nick) return v->value;
  return 0;
}

const char *dictionary_nick(int value) {
  for (const GEnumValue *v = kDictionaries; v->value_nick; v++)
    if (v->value == value) return v->value_nick;
  return DEFAULT_DICTIONARY;
}

struct Settings {
  int dictionary = dictionary_value(DEFAULT_DICTIONARY);
  std::string dictionary_file;  /* OpenCV custom dictionary YAML; overrides dictionary */
  bool post_messages = false;
  bool roi_meta = false;
  std::string ids;              /* id filter text, "" = every id */
  std::string board = "none", board_file; /* board-aware recovery (uwar::detect::BoardRecovery) */
};

const uw::Table<Settings> &table() {
  const GParamFlags rw = (GParamFlags) (G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  static const auto &t = *new uw::Table<Settings>{
      uw::in_group(kBuild, uw::enumeration("dictionary", "Dictionary",
          "Marker dictionary or tag family (the AprilTag families are apriltagdetect's only; the "
          "other detectors refuse them at start)", &Settings::dictionary, uw_dictionary_get_type, rw)),
      uw::in_group(kBuild, uw::string("dictionary-file", "Dictionary file",
          "OpenCV custom dictionary YAML (nmarkers, markersize, marker_0 ...); when set it "
          "replaces 'dictionary' and markers are reported under the file's base name",
          &Settings::dictionary_file, rw)),
      uw::boolean("post-messages", "Post messages",
          "Post a 'uw-markers' element message for every frame (also one with no marker)", &Settings::post_messages, rw),
      uw::boolean("roi-meta", "ROI meta",
          "Also attach a GstVideoRegionOfInterestMeta per marker (for encoders that act on ROIs); each "
          "carries a 'uw-marker' param (family, id, confidence, hamming, corners); ROI ids are unique per frame",
          &Settings::roi_meta, rw),
      uw::in_group(kIds, uw::string("ids", "Ids",
          "Keep only these marker ids, e.g. '0-8,21' (ids and inclusive ranges, comma-separated); "
          "others are dropped before the meta, the message and the upstream quads event. Empty = every id. "
          "Checked when the element starts",
          &Settings::ids, rw)),
      uw::in_group(kBuild, uw::string("board", "Board",
          "Board-aware recovery: none, baiae (3x3 DICT_6X6_50, ids 0-8), sheet (3x2, ids 0-5) or file "
          "(board-file). With a board, its markers not detected are decoded where the found ones put "
          "them (flagged recovered). Checked when the element starts",
          &Settings::board, rw)),
      uw::in_group(kBuild, uw::string("board-file", "Board file", "uwpose board file (one board) for board=file",
          &Settings::board_file, rw)),
  };
  return t;
}

struct Private {
  uw::Settings<Settings> settings; /* the properties, under the object lock */
  Settings frame;                  /* this frame's copy, streaming thread */
  State state;                     /* streaming thread only; new after stop */
  std::string factory_name;
};

}  // namespace

/* GObject zero-fills instances and runs no C++ constructor: the C++ state lives behind
 * a pointer in the instance-private area, made in init and deleted in finalize. */
typedef struct {
  Private *p;
} UwDetectorPrivate;

G_DEFINE_ABSTRACT_TYPE_WITH_CODE(UwDetector, uw_detector, GST_TYPE_BASE_TRANSFORM,
    G_ADD_PRIVATE(UwDetector)
    GST_DEBUG_CATEGORY_INIT(uw_detector_debug, "uwdetector", 0, "uwar marker detector base"));

static Private *priv_of(UwDetector *self) {
  return static_cast<UwDetectorPrivate *>(uw_detector_get_instance_private(self))->p;
}

static void uw_detector_init(UwDetector *self) {
  static_cast<UwDetectorPrivate *>(uw_detector_get_instance_private(self))->p = new Private();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
  /* Live: a frame that is already late is dropped here rather than detected, so latency
   * cannot grow when the machine can't keep up. */
  gst_base_transform_set_qos_enabled(GST_BASE_TRANSFORM(self), TRUE);
}

static void uw_detector_finalize(GObject *object) {
  delete priv_of(UW_DETECTOR(object));
  G_OBJECT_CLASS(uw_detector_parent_class)->finalize(object);
}

void uw_detector_settings_changed(UwDetector *self) { priv_of(self)->settings.touch(self, kBuild); }

void uw_detector_subclass_settings_changed(GObject *object, unsigned) {
  uw_detector_settings_changed(UW_DETECTOR(object));
}

uwar::detect::MarkerDetector *uw_detector_get_algorithm(UwDetector *self) {
  return priv_of(self)->state.detector.get();
}

void uw_detector_set_retry_rejected(UwDetector *self, bool on) { priv_of(self)->state.retry_wanted = on; }

/* The error domain a detector's settings failure belongs to (docs/errors.md). */
static void post_settings_error(UwDetector *self, const std::string &error) {
  GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", error.c_str()),
                    ("%s cannot build its detector", GST_OBJECT_NAME(self)));
}

/* The retry of rejected candidates (uwar::RejectedRetry), on when wanted, for the dictionary
 * the detector was built with; the detector itself is left as it is. */
static gboolean ensure_retry(UwDetector *self, bool wanted) {
  State &st = priv_of(self)->state;
  if (!wanted) {
    st.retry.reset();
    return TRUE;
  }
  if (st.retry && st.retry_built.dictionary == st.built.dictionary &&
      st.retry_built.dictionary_file == st.built.dictionary_file)
    return TRUE;
  try {
    st.retry = std::make_unique<uwar::detect::RejectedRetry>(
        uwar::detect::Codebook::resolve(st.built.dictionary, st.built.dictionary_file));
    st.retry_built = st.built;
  } catch (const std::exception &e) {
    post_settings_error(self, std::string("retry-rejected: ") + e.what());
    return FALSE;
  }
  return TRUE;
}

/* Rebuilds the algorithm from this frame's settings (p->frame). Posts the error and returns
 * FALSE when they are unusable. */
static gboolean ensure_detector(UwDetector *self) {
  Private *p = priv_of(self);
  const UwDetectorSettings common{dictionary_nick(p->frame.dictionary), p->frame.dictionary_file};
  const std::string &board = p->frame.board, &board_file = p->frame.board_file;

  UwDetectorClass *klass = UW_DETECTOR_GET_CLASS(self);
  if (p->state.detector && klass->update_detector && common.dictionary == p->state.built.dictionary &&
      common.dictionary_file == p->state.built.dictionary_file && board == p->state.built_board &&
      board_file == p->state.built_board_file &&
      klass->update_detector(self, p->state.detector.get()))
    return ensure_retry(self, p->state.retry_wanted);
  std::string family, error;
  uwar::detect::MarkerDetector *d = nullptr;
  std::unique_ptr<uwar::detect::BoardRecovery> recovery;
  if (!common.dictionary_file.empty() &&
      !uw_check_input_file(GST_ELEMENT(self), "dictionary-file", common.dictionary_file))
    return FALSE;
  if (board == "file" && !board_file.empty() && !uw_check_input_file(GST_ELEMENT(self), "board-file", board_file))
    return FALSE;
  try {
    d = klass->create_detector(self, common, &family, &error);
    /* Board-aware recovery: on whenever a board is named. */
    if (d) {
      if (auto b = uwar::detect::named_board(board, board_file)) {
        if (!b->family.empty() && b->family != family)
          throw uwar::Error("board '" + board + "' is made of " + b->family + " markers, the detector reads " + family);
        recovery = std::make_unique<uwar::detect::BoardRecovery>(
            *b, uwar::detect::Codebook::resolve(common.dictionary, common.dictionary_file));
      }
    }
  } catch (const cv::Exception &e) {  /* OpenCV refused the settings */
    delete d;
    GST_ELEMENT_ERROR(self, LIBRARY, SETTINGS, ("%s", e.what()),
                      ("%s cannot build its detector", GST_OBJECT_NAME(self)));
    return FALSE;
  } catch (const std::exception &e) {
    delete d;
    d = nullptr;
    error = e.what();
  }
  if (d && klass->check_frame_size && GST_VIDEO_INFO_WIDTH(&p->state.info) > 0 &&
      !klass->check_frame_size(self, d, GST_VIDEO_INFO_WIDTH(&p->state.info),
                               GST_VIDEO_INFO_HEIGHT(&p->state.info), &error)) {
    delete d;
    d = nullptr;
  }
  if (!d) {
    if (!error.empty()) post_settings_error(self, error);  /* empty: the subclass posted it */
    return FALSE;
  }
  p->state.detector.reset(d);
  p->state.built = common;
  p->state.built_board = board;
  p->state.built_board_file = board_file;
  p->state.recovery = std::move(recovery);
  p->state.family = family;
  p->state.family_quark = g_quark_from_string(family.c_str());
  GST_INFO_OBJECT(self, "detector ready, family %s", family.c_str());
  return ensure_retry(self, p->state.retry_wanted);
}

/* Parses this frame's id filter. Posts the error and returns FALSE when the text is
 * malformed (at start, or on the next frame when set while playing). */
static gboolean ensure_ids(UwDetector *self) {
  Private *p = priv_of(self);
  try {
    p->state.ids = uwar::detect::IdSet::parse(p->frame.ids);
  } catch (const uwar::Error &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("%s", e.what()),
                      ("%s: property 'ids'", GST_OBJECT_NAME(self)));
    return FALSE;
  }
  return TRUE;
}

static void reset_stream_state(UwDetector *self) {
  priv_of(self)->state.next_frame = 0;
  UwDetectorClass *klass = UW_DETECTOR_GET_CLASS(self);
  if (klass->reset) klass->reset(self);
}

/* Takes this frame's copy of the settings (the only read of them while running) and
 * rebuilds what changed since the last copy. */
static gboolean take_settings(UwDetector *self) {
  Private *p = priv_of(self);
  const unsigned changed = p->settings.copy(self, p->frame);
  if ((changed & kIds) && !ensure_ids(self)) return FALSE;
  if ((changed & kBuild) || !p->state.detector) return ensure_detector(self);
  return TRUE;
}

static gboolean uw_detector_start(GstBaseTransform *trans) {
  UwDetector *self = UW_DETECTOR(trans);
  GstElementFactory *factory = gst_element_get_factory(GST_ELEMENT(self));
  priv_of(self)->factory_name = factory ? GST_OBJECT_NAME(factory) : G_OBJECT_TYPE_NAME(self);
  priv_of(self)->settings.touch(self);  /* everything is built anew */
  gst_video_info_init(&priv_of(self)->state.info);  /* no caps yet */
  uw_settings_refusal_forget(GST_ELEMENT(self));
  reset_stream_state(self);
  return take_settings(self);
}

static gboolean uw_detector_stop(GstBaseTransform *trans) {
  uw::reset(priv_of(UW_DETECTOR(trans))->state);
  return TRUE;
}

static gboolean uw_detector_set_caps(GstBaseTransform *trans, GstCaps *incaps, GstCaps *outcaps) {
  UwDetector *self = UW_DETECTOR(trans);
  State &st = priv_of(self)->state;
  if (!gst_video_info_from_caps(&st.info, incaps)) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, (NULL), ("invalid caps %" GST_PTR_FORMAT, incaps));
    return FALSE;
  }
  UwDetectorClass *klass = UW_DETECTOR_GET_CLASS(self);
  std::string error;
  if (st.detector && klass->check_frame_size &&
      !klass->check_frame_size(self, st.detector.get(), GST_VIDEO_INFO_WIDTH(&st.info),
                               GST_VIDEO_INFO_HEIGHT(&st.info), &error)) {
    uw_settings_checked(GST_ELEMENT(self), FALSE, error, GST_VIDEO_INFO_WIDTH(&st.info));  /* once per caps */
    gst_video_info_init(&st.info);
    return FALSE;
  }
  uw_settings_refusal_forget(GST_ELEMENT(self));
  return TRUE;
}

static gboolean uw_detector_sink_event(GstBaseTransform *trans, GstEvent *event) {
  switch (GST_EVENT_TYPE(event)) {
    case GST_EVENT_FLUSH_STOP:
    case GST_EVENT_STREAM_START:
      reset_stream_state(UW_DETECTOR(trans));
      break;
    default:
      break;
  }
  return GST_BASE_TRANSFORM_CLASS(uw_detector_parent_class)->sink_event(trans, event);
}

/* One ROI meta per marker, with the whole detection as its "uw-marker" param. ROI ids are
 * unique on the buffer: numbered on from the highest one already there (another detector
 * upstream may have added some). */
static void add_roi_metas(GstBuffer *buf, const UwMarkerMeta *meta, const char *family) {
  gint next_id = 0;
  gpointer iter = NULL;
  while (GstMeta *m = gst_buffer_iterate_meta_filtered(buf, &iter, GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE))
    next_id = MAX(next_id, ((GstVideoRegionOfInterestMeta *) m)->id + 1);
  for (guint i = 0; i < meta->markers->len; i++) {
    const UwMarker *m = &g_array_index(meta->markers, UwMarker, i);
    float x0 = m->corners[0], x1 = m->corners[0], y0 = m->corners[1], y1 = m->corners[1];
    for (int k = 1; k < 4; k++) {
      x0 = MIN(x0, m->corners[2 * k]); x1 = MAX(x1, m->corners[2 * k]);
      y0 = MIN(y0, m->corners[2 * k + 1]); y1 = MAX(y1, m->corners[2 * k + 1]);
    }
    x0 = CLAMP(x0, 0.f, (float) meta->width); x1 = CLAMP(x1, 0.f, (float) meta->width);
    y0 = CLAMP(y0, 0.f, (float) meta->height); y1 = CLAMP(y1, 0.f, (float) meta->height);
    GstVideoRegionOfInterestMeta *roi = gst_buffer_add_video_region_of_interest_meta(
        buf, family, (guint) x0, (guint) y0, (guint) (x1 - x0 + 1), (guint) (y1 - y0 + 1));
    roi->id = next_id++;
    roi->parent_id = -1;
    GValue corners = G_VALUE_INIT, v = G_VALUE_INIT;
    gst_value_array_init(&corners, 8);
    g_value_init(&v, G_TYPE_DOUBLE);
    for (int k = 0; k < 8; k++) {
      g_value_set_double(&v, m->corners[k]);
      gst_value_array_append_value(&corners, &v);
    }
    g_value_unset(&v);
    GstStructure *s = gst_structure_new("uw-marker", "family", G_TYPE_STRING, family, "id", G_TYPE_INT, m->id,
                                        "confidence", G_TYPE_DOUBLE, (gdouble) m->confidence,
                                        "hamming", G_TYPE_INT, m->hamming, NULL);
    gst_structure_take_value(s, "corners", &corners);
    gst_video_region_of_interest_meta_add_param(roi, s);
  }
}

static void uw_detector_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  State &st = priv_of(UW_DETECTOR(trans))->state;
  st.frame = st.next_frame++;
}

static GstFlowReturn uw_detector_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  UwDetector *self = UW_DETECTOR(trans);
  Private *p = priv_of(self);
  State &st = p->state;
  const guint64 t0 = uw_now_us();

  if (!take_settings(self)) return GST_FLOW_ERROR;
  const bool post_messages = p->frame.post_messages, roi_meta = p->frame.roi_meta;

  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &st.info, buf, GST_MAP_READ)) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("could not map the video frame"), (NULL));
    return GST_FLOW_ERROR;
  }
  const cv::Mat gray = uw_gray_of(&frame, st.gray_scratch);
  const std::vector<uwar::Quad> *rejected = nullptr;
  try {
    st.detector->detect(gray, st.markers);
    rejected = &st.detector->rejected();
    /* The second look at the rejected candidates, on locally normalised patches: what it
     * decodes is no longer a rejected candidate for board recovery or uwauto. */
    if (st.retry && !rejected->empty()) {
      st.retry->retry(gray, *rejected, st.markers, &st.still_rejected);
      rejected = &st.still_rejected;
    }
    if (st.recovery) st.recovery->recover(gray, st.markers, *rejected);
  } catch (const std::exception &e) {  /* cv::Exception, uwar::Error, bad_alloc: never past a GStreamer callback */
    gst_video_frame_unmap(&frame);
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("detection failed: %s", e.what()), (NULL));
    return GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&frame);
  /* The id filter: what it drops reaches neither the meta nor the message nor the quads event. */
  if (!st.ids.all())
    st.markers.erase(std::remove_if(st.markers.begin(), st.markers.end(),
                                    [&](const uwar::Marker &m) { return !st.ids.contains(m.id); }),
                     st.markers.end());

  UwMarkerMeta *meta = uw_buffer_add_marker_meta(buf, p->factory_name.c_str(), GST_VIDEO_INFO_WIDTH(&st.info), GST_VIDEO_INFO_HEIGHT(&st.info));
  meta->frame = st.frame;
  for (const uwar::Marker &m : st.markers) {
    UwMarker um;
    uw_marker_init(&um);
    um.id = m.id;
    um.family = st.family_quark;
    for (int k = 0; k < 4; k++) {
      um.corners[2 * k] = m.corners[k].x;
      um.corners[2 * k + 1] = m.corners[k].y;
    }
    um.hamming = m.hamming;
    um.confidence = m.confidence;
    um.flags = m.flags; /* uwar::MarkerFlag and UwMarkerFlags share their bits */
    uw_marker_meta_add_marker(meta, &um);
  }
  if (roi_meta) add_roi_metas(buf, meta, st.family.c_str());
  const guint64 elapsed = uw_now_us() - t0;
  meta->detect_time_us = elapsed;
  uw_buffer_add_timing(buf, GST_OBJECT_NAME(self), elapsed);

  /* Marker-based enhancers upstream (uwmbwb) steer by these. */
  /* ... and uwauto by the ids, confidences and rejected candidates. */
  static_assert(sizeof(uwar::Quad) == 8 * sizeof(float), "a Quad is 8 packed floats");
  gst_pad_push_event(GST_BASE_TRANSFORM_SINK_PAD(trans),
      uw_marker_quads_event_new_full(meta, rejected->empty() ? nullptr
                                     : reinterpret_cast<const gfloat *>(rejected->data()),
                                     (guint) rejected->size()));
  if (post_messages)
    gst_element_post_message(GST_ELEMENT(self), gst_message_new_element(GST_OBJECT(self),
        uw_marker_meta_to_structure(meta, buf, &trans->segment)));
  return GST_FLOW_OK;
}

static void uw_detector_class_init(UwDetectorClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->finalize = uw_detector_finalize;
  uw::install(gobject_class, table(), [](GObject *o) { return &priv_of(UW_DETECTOR(o))->settings; });
  uw_element_class_name_by_factory(gobject_class);

  uw_add_video_pad_templates(element_class, UW_LUMA_FORMATS ", " UW_PACKED_RGB_FORMATS);

  trans_class->start = GST_DEBUG_FUNCPTR(uw_detector_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(uw_detector_stop);
  trans_class->set_caps = GST_DEBUG_FUNCPTR(uw_detector_set_caps);
  trans_class->sink_event = GST_DEBUG_FUNCPTR(uw_detector_sink_event);
  trans_class->before_transform = GST_DEBUG_FUNCPTR(uw_detector_before_transform);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(uw_detector_transform_ip);
  trans_class->passthrough_on_same_caps = FALSE;
  trans_class->transform_ip_on_passthrough = FALSE;

  gst_type_mark_as_plugin_api(UW_TYPE_DETECTOR, (GstPluginAPIFlags) 0);
  gst_type_mark_as_plugin_api(uw_dictionary_get_type(), (GstPluginAPIFlags) 0);
}
