// Synthetic underwater marker video with exact ground truth: a planar marker target
// seen by a pinhole camera (optional radial distortion) moving along a path, imaged
// through water (attenuation, backscatter, forward scattering, depth colour cast,
// marine snow, caustics, sensor noise). GStreamer-free; docs/uwscenesrc.md has the model.
//
// Target frame: origin at the target's centre, x right, y down (as printed), z into the
// target; a camera looking straight at the printed side has rotation identity. Units: metres.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar {
namespace scene {

// Jerlov water types (Jerlov 1976): oceanic I, IA, IB, II, III and coastal 1C .. 9C.
const std::vector<std::string> &water_type_names();

enum class Path { Approach, Orbit, Handheld, File };
const char *path_name(Path p);
Path path_from_name(const std::string &name);  // throws uwar::Error naming the choices

// One trajectory sample: the camera centre (x, y, z) in the target frame and the
// camera-to-target rotation as a Rodrigues vector (rx, ry, rz), at time t seconds.
struct PoseSample {
  double t;
  cv::Vec3d position;
  cv::Vec3d rotation;
};
// Reads CSV lines "t, x, y, z, rx, ry, rz" ('#' comments and blank lines skipped, t
// increasing; positions and rotations within +-1000 m / rad); throws uwar::Error naming
// the file and line of the first bad one. Only a regular file of at most
// kMaxTrajectoryFileBytes is read (uwar::FileError otherwise, uwar/io/files.hpp).
constexpr size_t kMaxTrajectoryFileBytes = 64u << 20;
// backdrop-location: an image file of at most this many bytes.
constexpr size_t kMaxBackdropFileBytes = 256u << 20;
std::vector<PoseSample> load_trajectory(const std::string &path);

struct SceneParams {
  // Target: `target` is "sheet" (A4, 2x3 markers of 7 cm, 1 cm apart), "baiae" (3x3 of
  // 19 cm, 5 cm apart) or "single" (one 15 cm marker); apply_target_preset fills
  // the numbers below from it.
  std::string target = "sheet";
  std::string dictionary = "DICT_6X6_50";  // any ArUco dictionary name, or tag36h11/tag25h9/tag16h5
  double marker_size = 0.07;   // marker side incl. its black border, m
  int columns = 3, rows = 2;
  double gap = 0.01;           // between neighbouring markers, m
  int first_id = 0;            // ids run row by row from here
  // White quiet zone around the grid; never narrower than 0.2 x marker_size.
  double margin = 0.02;
  // Size of the white sheet the grid is centred on; 0: the grid plus its margin.
  double sheet_width = 0.0, sheet_height = 0.0;
  // Camera.
  int width = 1920, height = 1080;
  double fps = 30.0;
  double hfov_deg = 90.0;      // horizontal field of view (when focal_px is 0)
  double focal_px = 0.0;       // focal length in pixels; overrides hfov when > 0
  double k1 = 0.0, k2 = 0.0;   // radial distortion (OpenCV model)
  // Path over path_seconds: approach from far_distance to near_distance, orbit at
  // orbit_distance, handheld shake around handheld_distance, or a trajectory file.
  Path path = Path::Approach;
  std::string trajectory_location;
  double path_seconds = 30.0;
  // Frame n shows the scene at time n * frame_step / fps (1: every frame; 6: every 6th frame of
  // the path, a sparse sample of a long clip with the same frame period, so the motion blur and
  // the encoder's bits per frame stay those of the full clip).
  int frame_step = 1;
  double far_distance = 6.0, near_distance = 0.6;
  // Water: turbidity scales the water type's beam attenuation and scattering (0 = clear).
  std::string water_type = "3C";
  double turbidity = 1.0;      // 0 .. 10
  double depth = 6.0;          // m below the surface (sunlight fall-off)
  double noise = 1.0;          // sensor noise scale (0 = none)
  double particles = 1.0;      // marine snow density scale (0 = none)
  double caustics = 0.0;       // caustic light strength (0 = none .. 1)
  uint64_t seed = 0;
  std::string backdrop_location;  // photo behind the target; empty: the 3D seabed below
  // Scene content (0 / false = none, the defaults of a custom scene; the environments set them).
  double floor_depth = 1.2;    // seabed this far below the target's centre, m (sheet targets;
                               // the baiae board lies on its mosaic floor)
  bool hand = false;           // a diver's gloved hand holds the sheet's left edge, the
                               // thumb now and then over the first marker column
  double fish = 0.0;           // fish passing in front of the target (0 = none .. 20; 4 per unit)
  double torch = 0.0;          // torch cone from the camera (0 = none .. 10; 1 ~ sunlight at 1 m)
  double torch_angle = 23.0;   // the cone's half-width in degrees, where its light is half (5 .. 80)
  double vignetting = 0.0;     // lens vignetting (0 = none .. 1: corners at 1 - 0.6 x it)
  double motion_blur = 0.0;    // exposure time in frame periods over which motion smears (0 .. 1)
  double grain = 0.0;          // spatial correlation of the camera's noise after its processing
                               // and compression (0 = independent pixels .. 1 = blotches ~3 px)
  // The camera's own white balance, applied to its linear signal (noise included) before the
  // 8-bit video: per-channel gains (veil_max / veil_c)^white_balance toward the water's veiling
  // light (each at most kMaxCameraWbGain; 0 = none: the water's cast as the sensor sees it,
  // 1 = the open water made grey). camera_white_balance_gains() gives them.
  double white_balance = 0.0;
};

// The camera's white-balance gains (B, G, R) for p: 1, 1, 1 at white_balance 0.
constexpr double kMaxCameraWbGain = 4.0;
std::array<double, 3> camera_white_balance_gains(const SceneParams &p);

// Fills marker_size, columns, rows, gap, margin and dictionary from p.target;
// throws uwar::Error for an unknown preset name.
void apply_target_preset(SceneParams &p);
const std::vector<std::string> &target_preset_names();

// The chapter's four recording sites (Table 2 of Cejka & Liarokapis) as full settings;
// "custom" leaves p alone. Throws uwar::Error naming the choices for an unknown name.
void apply_environment(const std::string &env, SceneParams &p);
const std::vector<std::string> &environment_names();

struct TruthMarker {
  int id = 0;
  std::string family;
  std::array<cv::Point2f, 4> corners{};  // TL, TR, BR, BL; integer = pixel centre
  float visible_fraction = 0.f;          // inside the frame and not hidden (particles, fish, hand)
  bool occluded = false;                 // something in front hides part of it
  float distance = 0.f;                  // camera centre to marker centre, m
};

struct FrameTruth {
  uint64_t frame = 0;
  double time = 0.0;                     // seconds
  cv::Matx33d camera_matrix;
  cv::Vec<double, 5> distortion;         // k1 k2 p1 p2 k3
  cv::Vec3d rvec, tvec;                  // target-to-camera transform
  std::vector<TruthMarker> markers;      // every marker in front of the camera
};

// One JSON object (no newline) for a truth file: frame, pts (ns, -1 unknown), time,
// camera {matrix, distortion, rvec, tvec} and markers [{id, family, corners, visible, occluded,
// distance}].
std::string truth_json(const FrameTruth &truth, int64_t pts_ns);

// Level 0 of the target texture holds at most this many texels (bytes): a target of 20 x 2
// markers 5 m apart would otherwise need gigabytes.
constexpr double kMaxTextureTexels = 32.0 * (1 << 20);

// Calling-thread CPU time per stage of SceneRenderer::render, accumulated over frames (for
// bench_scene: with one OpenCV thread every stage's whole cost lands on the calling thread).
struct RenderStageTimes {
  enum Stage { Background, Target, Water, MotionBlur, Scatter, Particles, Sensor, Truth, kCount };
  double ms[kCount] = {};
  uint64_t frames = 0;
  // false: the calling thread's CPU time (all of a stage's work when OpenCV runs one thread);
  // true: wall time, which shows the stages that do not use the other threads.
  bool wall = false;
  static const char *name(int stage);
};

class SceneRenderer {
 public:
  // Validates everything (dictionary, ids, backdrop file, trajectory file, ranges) and
  // throws uwar::Error naming the bad value or file.
  explicit SceneRenderer(const SceneParams &params);
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer &) = delete;
  SceneRenderer &operator=(const SceneRenderer &) = delete;

  // Renders frame `index` into out (8-bit, 3 channels, width x height; reallocated only
  // when it has another size or type); rgb selects R,G,B byte order instead of B,G,R.
  // Bit-identical for the same params, seed and index.
  void render(uint64_t index, cv::Mat &out, FrameTruth &truth, bool rgb = false);

  // The truth alone (camera pose, corners, distance), no pixels, no occlusion.
  void pose_at(double t, cv::Vec3d &rvec, cv::Vec3d &tvec) const;
  const SceneParams &params() const { return p_; }
  // Adds each later render's stage times to *t (nullptr: off, the default).
  void set_stage_times(RenderStageTimes *t) { stage_times_ = t; }
  // For tests: render with the plain passes the fast ones must reproduce (the target ray-cast
  // over the whole frame, the background at every pixel, scalar arithmetic instead of SIMD).
  void set_reference_passes(bool on);
  cv::Matx33d camera_matrix() const { return K_; }
  // Marker corners in the target frame, TL, TR, BR, BL (z = 0), by marker index.
  const std::vector<std::array<cv::Point3f, 4>> &marker_corners() const { return obj_corners_; }
  const std::vector<int> &marker_ids() const { return ids_; }
  // The target texture: bytes of all its levels, and texels per marker cell at the finest
  // (at most 32: fewer when no frame of the path shows a cell that large, or when the sheet
  // is so large that kMaxTextureTexels would be exceeded; docs/uwscenesrc.md).
  size_t texture_bytes() const;
  int texels_per_cell() const;

 private:
  double max_centre_scale(const std::vector<PoseSample> &trajectory) const;
  struct Impl;
  SceneParams p_;
  cv::Matx33d K_;
  std::vector<std::array<cv::Point3f, 4>> obj_corners_;
  std::vector<int> ids_;
  Impl *impl_;
  RenderStageTimes *stage_times_ = nullptr;
};

}  // namespace scene
}  // namespace uwar
