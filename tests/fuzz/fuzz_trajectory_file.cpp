// Camera trajectory CSV files of uwscenesrc: finite poses at increasing times, or
// uwar::Error naming the line, nothing else; a scene on an accepted trajectory renders
// finite camera poses and truth.
#include "fuzz_util.h"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/scene/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  const std::string path = uwfuzz::as_file(data, size, ".csv");
  std::vector<uwar::scene::PoseSample> poses;
  try {
    poses = uwar::scene::load_trajectory(path);
  } catch (const uwar::Error &) {
    return 0;
  }
  uwfuzz::require(!poses.empty(), "a trajectory has poses");
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto &p = poses[i];
    uwfuzz::require(uwfuzz::finite(p.t), "time finite");
    for (int k = 0; k < 3; ++k)
      uwfuzz::require(uwfuzz::finite(p.position[k]) && uwfuzz::finite(p.rotation[k]), "pose finite");
    uwfuzz::require(i == 0 || p.t > poses[i - 1].t, "times increase");
  }
  // What uwscenesrc does with it, on a tiny frame: poses interpolated between samples.
  uwar::scene::SceneParams params;
  params.width = 16;
  params.height = 16;
  params.path = uwar::scene::Path::File;
  params.trajectory_location = path;
  params.particles = 0;
  try {
    uwar::scene::SceneRenderer scene(params);
    const double times[] = {poses.front().t - 1, poses.front().t, 0.5 * (poses.front().t + poses.back().t),
                            poses.back().t, poses.back().t + 1};
    for (double t : times) {
      if (!uwfuzz::finite(t)) continue;
      cv::Vec3d rvec, tvec;
      scene.pose_at(t, rvec, tvec);
      for (int k = 0; k < 3; ++k)
        uwfuzz::require(uwfuzz::finite(rvec[k]) && uwfuzz::finite(tvec[k]), "interpolated pose finite");
    }
    cv::Mat frame;
    uwar::scene::FrameTruth truth;
    scene.render(0, frame, truth);
    uwfuzz::require(frame.rows == 16 && frame.cols == 16 && frame.type() == CV_8UC3, "frame size and type");
    for (const auto &m : truth.markers)
      for (const auto &c : m.corners) uwfuzz::require(uwfuzz::finite(c), "truth corners finite");
  } catch (const uwar::Error &) {
  }
  return 0;
}
