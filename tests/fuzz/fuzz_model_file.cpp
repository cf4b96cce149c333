// Wavefront OBJ models: a mesh whose faces index existing, finite vertices, or
// uwar::Error naming the line, nothing else.
#include "fuzz_util.h"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/render/model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  const std::string path = uwfuzz::as_file(data, size, ".obj");
  try {
    const uwar::render::Model m = uwar::render::load_obj(path);
    uwfuzz::require(!m.faces.empty(), "a model has faces");
    for (const cv::Point3f &v : m.vertices) uwfuzz::require(uwfuzz::finite(v), "vertices finite");
    for (const uwar::render::Model::Face &f : m.faces) {
      uwfuzz::require(f.vertices.size() >= 3, "a face has 3 vertices or more");
      for (int i : f.vertices)
        uwfuzz::require(i >= 0 && (size_t) i < m.vertices.size(), "face indices in range");
    }
  } catch (const uwar::Error &) {
  }
  return 0;
}
