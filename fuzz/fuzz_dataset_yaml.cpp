// dataset.yaml, in a folder that holds a sequence folder and one file of each optional kind, so
// that manifests naming them get past the existence checks to the rest of the reader.

#include <fstream>

#include "fuzz_input.h"
#include "multimesh/data/dataset.h"

namespace {
namespace fs = std::filesystem;

fs::path dataset_dir() {
  static const fs::path dir = [] {
    const fs::path d = mm::fuzz::scratch_dir() / "dataset";
    fs::create_directories(d / "seq");
    for (const char* name : {"odom.txt", "gt.txt", "loops.txt", "mesh.ply"}) {
      std::ofstream(d / name) << "\n";
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path dir = dataset_dir();
  mm::fuzz::write_input("dataset/dataset.yaml", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const mm::DatasetManifest dataset = mm::load_dataset(dir);
    MM_FUZZ_CHECK(!dataset.robots.empty());
    for (const mm::RobotRecording& robot : dataset.robots) {
      MM_FUZZ_CHECK(!robot.id.empty());
      MM_FUZZ_CHECK(robot.camera.valid());
      MM_FUZZ_CHECK(fs::is_directory(robot.sequence_dir));
      MM_FUZZ_CHECK(&dataset.robot(robot.id) == &robot);
    }
  });
  return 0;
}
