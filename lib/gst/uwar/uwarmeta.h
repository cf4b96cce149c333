/* uwar marker and timing metadata: the public interface of every uwar element.
 *
 * A detector attaches one UwMarkerMeta per buffer (one per detector when several
 * run in a chain); uwscenesrc attaches one flagged UW_MARKER_META_FLAG_TRUTH with
 * the exact ground truth; uwpose fills the pose fields of the markers it solves.
 * Corners are in pixels of the frame the meta describes (width x height) and follow
 * when videoscale scales the frame.
 *
 * Every uwar element appends its processing time to the buffer's UwTimingMeta.
 */
#ifndef UWAR_META_H
#define UWAR_META_H

#include <gst/gst.h>

G_BEGIN_DECLS

typedef enum {
  UW_MARKER_META_FLAG_NONE = 0,
  UW_MARKER_META_FLAG_TRUTH = 1 << 0, /* ground truth, not a detection */
} UwMarkerMetaFlags;

/* How a marker came to be reported (UwMarker.flags). */
typedef enum {
  UW_MARKER_FLAG_NONE = 0,
  UW_MARKER_FLAG_TRACKED = 1 << 0,   /* not detected in this frame: carried by a tracker */
  UW_MARKER_FLAG_RECOVERED = 1 << 1, /* decoded by a second look (board-aware recovery, a
                                        retry on a predicted or rejected quad) */
  UW_MARKER_FLAG_OCCLUDED = 1 << 2,  /* truth: partly hidden by something in front of it */
} UwMarkerFlags;

/* One marker. */
typedef struct {
  gint id;
  GQuark family;        /* "DICT_6X6_50", "tag36h11", custom dictionary file name, ... */
  gfloat corners[8];    /* x0,y0 .. x3,y3: top-left, top-right, bottom-right, bottom-left */
  gint hamming;         /* bits corrected when decoding */
  gfloat confidence;    /* decision margin in grey levels */
  /* Pose of the marker in the camera frame (OpenCV convention), filled by uwpose. */
  gboolean has_pose;
  gdouble rvec[3];
  gdouble tvec[3];      /* metres */
  gdouble reprojection_error; /* RMS, pixels */
  gint board_id;        /* index of the board it belongs to, -1 for none */
  /* Truth only (UW_MARKER_META_FLAG_TRUTH): fraction of the marker visible in the
   * frame and not hidden by particles, and its distance from the camera in metres. */
  gfloat visible_fraction;
  gfloat distance;
  guint flags;          /* UwMarkerFlags */
} UwMarker;

/* Pose of one board (several markers carrying one object), filled by uwpose. */
typedef struct {
  gint id;
  gdouble rvec[3];
  gdouble tvec[3];
  gint n_markers;
  gdouble reprojection_error;
  GQuark name;          /* the board's name ("baiae", "grid", a board file's name), 0 if unknown */
} UwBoardPose;

typedef struct {
  GstMeta meta;
  UwMarkerMetaFlags flags;
  GQuark detector;        /* element factory name of the producer, e.g. "uwaruco" */
  gint width, height;     /* frame size the corners refer to */
  guint64 frame;          /* index of the frame in the stream, from 0 */
  guint64 detect_time_us; /* time the detector spent on this frame */
  GArray *markers;        /* of UwMarker */
  GArray *boards;         /* of UwBoardPose */
  /* Camera the frame was taken (truth: rendered) with, when known. */
  gboolean has_camera;
  gdouble camera_matrix[9];  /* row-major 3x3 */
  gdouble distortion[5];     /* k1 k2 p1 p2 k3 */
  gdouble camera_rvec[3];    /* target-to-camera transform (truth) */
  gdouble camera_tvec[3];
} UwMarkerMeta;

GType uw_marker_meta_api_get_type (void);
const GstMetaInfo *uw_marker_meta_get_info (void);
#define UW_MARKER_META_API_TYPE (uw_marker_meta_api_get_type ())
#define UW_MARKER_META_INFO (uw_marker_meta_get_info ())

/**
 * uw_buffer_add_marker_meta: (skip)
 * Adds an empty meta.
 */
UwMarkerMeta *uw_buffer_add_marker_meta (GstBuffer *buffer, const gchar *detector,
    gint width, gint height);
/**
 * uw_buffer_get_marker_meta:
 * @buffer: a buffer
 * @detector: (nullable): element factory name of the detector, or %NULL for any
 *
 * The newest detection meta (not truth) of @detector, or of any detector when NULL.
 *
 * Returns: (transfer none) (nullable): the meta, owned by @buffer
 */
UwMarkerMeta *uw_buffer_get_marker_meta (GstBuffer *buffer, const gchar *detector);
/**
 * uw_buffer_get_truth_meta:
 * @buffer: a buffer
 *
 * Returns: (transfer none) (nullable): the truth meta, or %NULL
 */
UwMarkerMeta *uw_buffer_get_truth_meta (GstBuffer *buffer);

/* A marker with every field zero/unknown: board_id -1, visible_fraction 1, distance -1. */
void uw_marker_init (UwMarker *marker);
void uw_marker_meta_add_marker (UwMarkerMeta *meta, const UwMarker *marker);
guint uw_marker_meta_n_markers (const UwMarkerMeta *meta);
/**
 * uw_marker_meta_get_marker:
 * @meta: a marker meta
 * @index: 0 .. n_markers - 1
 *
 * Returns: (transfer none): the marker, owned by the meta
 */
UwMarker *uw_marker_meta_get_marker (UwMarkerMeta *meta, guint index);
const gchar *uw_marker_family (const UwMarker *marker);
const gchar *uw_marker_meta_detector (const UwMarkerMeta *meta);

/* For bindings (GObject-Introspection: Python's gi reaches no C array or GArray field). */
/**
 * uw_marker_get_corner:
 * @marker: a marker
 * @index: corner 0 .. 3 (top-left, top-right, bottom-right, bottom-left)
 * @x: (out): x in pixels
 * @y: (out): y in pixels
 */
void uw_marker_get_corner (const UwMarker *marker, guint index, gfloat *x, gfloat *y);
/**
 * uw_marker_get_pose:
 * @marker: a marker
 * @rvec: (out caller-allocates) (array fixed-size=3): rotation vector
 * @tvec: (out caller-allocates) (array fixed-size=3): translation, metres
 *
 * Returns: whether the marker has a pose (uwpose ran)
 */
gboolean uw_marker_get_pose (const UwMarker *marker, gdouble *rvec, gdouble *tvec);
guint uw_marker_meta_n_boards (const UwMarkerMeta *meta);
/**
 * uw_marker_meta_get_board:
 * @meta: a marker meta
 * @index: 0 .. n_boards - 1
 *
 * Returns: (transfer none): the board pose, owned by the meta
 */
UwBoardPose *uw_marker_meta_get_board (UwMarkerMeta *meta, guint index);
/**
 * uw_board_pose_name:
 * @board: a board pose
 *
 * Returns: (nullable): the board's name, or %NULL when unknown
 */
const gchar *uw_board_pose_name (const UwBoardPose *board);

/* Timing: one entry per element that processed the buffer, in pipeline order. */
typedef struct {
  GQuark element;   /* element name, e.g. "uwmbwb0" */
  guint64 time_us;
} UwTiming;

typedef struct {
  GstMeta meta;
  GArray *entries;  /* of UwTiming */
} UwTimingMeta;

GType uw_timing_meta_api_get_type (void);
const GstMetaInfo *uw_timing_meta_get_info (void);
#define UW_TIMING_META_API_TYPE (uw_timing_meta_api_get_type ())

/**
 * uw_buffer_get_timing_meta:
 * @buffer: a buffer
 *
 * Returns: (transfer none) (nullable): the timing meta, or %NULL
 */
UwTimingMeta *uw_buffer_get_timing_meta (GstBuffer *buffer);
/* Appends (element, time_us), adding the meta when the buffer has none. */
void uw_buffer_add_timing (GstBuffer *buffer, const gchar *element, guint64 time_us);

/* Upstream custom event sent by every detector per frame: the marker quads it found,
 * for marker-based enhancers (uwmbwb). Structure "uw-marker-quads" with fields
 * detector (string), frame (guint64), width, height (int), quads (GstValueArray of
 * doubles, 8 per marker in corner order). */
#define UW_MARKER_QUADS_EVENT_NAME "uw-marker-quads"
/**
 * uw_marker_quads_event_new: (skip)
 */
GstEvent *uw_marker_quads_event_new (const UwMarkerMeta *meta);
/**
 * uw_marker_quads_event_parse: (skip)
 * TRUE when @event is a quads event; fills @quads (8 floats per marker, may be NULL).
 */
gboolean uw_marker_quads_event_parse (GstEvent *event, gint *width, gint *height,
    GArray *quads);

/* The "uw-markers" element message of a meta, as documented in docs/metadata.md.
 * Timestamps come from the buffer and the segment. @meta may be NULL (a buffer without
 * a detection): then markers is empty, detector "", frame, width and height 0. */
/**
 * uw_marker_meta_to_structure:
 * @meta: (nullable): a marker meta
 * @buffer: its buffer
 * @segment: (nullable): the segment, for stream and running time
 *
 * Returns: (transfer full): the message structure
 */
GstStructure *uw_marker_meta_to_structure (const UwMarkerMeta *meta, GstBuffer *buffer,
    const GstSegment *segment);

G_END_DECLS

#endif /* UWAR_META_H */
