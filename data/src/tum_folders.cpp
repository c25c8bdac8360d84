#include "multimesh/data/tum_folders.h"

#include <iomanip>
#include <sstream>
#include <system_error>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

bool is_tum_folder(const fs::path& dir) {
  std::error_code ec;
  return fs::is_directory(dir, ec) && fs::exists(dir / "rgb.txt", ec) &&
         fs::exists(dir / "depth.txt", ec) && !fs::exists(dir / "dataset.yaml", ec);
}

namespace {

// TUM RGB-D's published calibration of its Kinects (vision.in.tum.de, "File Formats": camera
// calibration). fr3's images were undistorted by the recording driver: no distortion.
PinholeCamera published(double fx, double fy, double cx, double cy,
                        std::array<double, 5> distortion) {
  PinholeCamera c{640, 480, fx, fy, cx, cy, 5000.0};
  c.distortion = distortion;
  return c;
}

std::vector<double> numbers_of(const std::string& spec) {
  std::vector<double> values;
  std::stringstream s(spec);
  for (std::string item; std::getline(s, item, ',');) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size()) {
      throw InputError("--camera '" + spec + "': '" + item + "' is not a number");
    }
    values.push_back(v);
  }
  return values;
}

}  // namespace

PinholeCamera tum_camera(const std::string& spec) {
  if (spec == "fr1")
    return published(517.3, 516.5, 318.6, 255.3, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633});
  if (spec == "fr2")
    return published(520.9, 521.0, 325.1, 249.7, {0.2312, -0.7849, -0.0033, -0.0001, 0.9172});
  if (spec == "fr3") return published(535.4, 539.2, 320.1, 247.6, {});
  const std::vector<double> v = numbers_of(spec);
  if (v.size() != 6 && v.size() != 7) {
    throw InputError("--camera '" + spec +
                     "': give fr1, fr2, fr3 or W,H,fx,fy,cx,cy[,depth_scale]");
  }
  PinholeCamera c{int(v[0]), int(v[1]), v[2], v[3], v[4], v[5], v.size() == 7 ? v[6] : 5000.0};
  if (double(c.width) != v[0] || double(c.height) != v[1] || !c.valid()) {
    throw InputError("--camera '" + spec + "': not a valid camera (whole positive sizes, " +
                     "positive focal lengths and depth scale)");
  }
  return c;
}

DatasetManifest tum_folders_dataset(const std::vector<fs::path>& folders,
                                    const PinholeCamera& camera) {
  if (folders.empty()) throw InputError("no TUM folder given");
  if (folders.size() > 26) throw InputError("at most 26 TUM folders (robots a to z)");
  DatasetManifest d;
  d.name = folders.size() == 1 ? fs::absolute(folders[0]).lexically_normal().filename().string()
                               : std::to_string(folders.size()) + " TUM folders";
  for (std::size_t k = 0; k < folders.size(); ++k) {
    const fs::path dir = fs::absolute(folders[k]).lexically_normal();
    if (!is_tum_folder(dir)) {
      throw InputError(dir,
                       "not a dataset folder (no dataset.yaml) nor a TUM RGB-D folder "
                       "(rgb.txt and depth.txt)");
    }
    RobotRecording r;
    r.id = std::string(1, char('a' + k));
    r.camera = camera;
    r.sequence_dir = dir;
    std::error_code ec;
    if (fs::exists(dir / "groundtruth.txt", ec)) r.groundtruth = dir / "groundtruth.txt";
    d.robots.push_back(r);
  }
  return d;
}

namespace {

void write_camera(std::ostream& s, const PinholeCamera& c, const std::string& indent) {
  s << indent << "width: " << c.width << "\n"
    << indent << "height: " << c.height << "\n"
    << indent << "fx: " << c.fx << "\n"
    << indent << "fy: " << c.fy << "\n"
    << indent << "cx: " << c.cx << "\n"
    << indent << "cy: " << c.cy << "\n"
    << indent << "depth_scale: " << c.depth_scale << "\n";
  if (c.distorted()) {
    s << indent << "distortion: [" << c.distortion[0] << ", " << c.distortion[1] << ", "
      << c.distortion[2] << ", " << c.distortion[3] << ", " << c.distortion[4] << "]\n";
  }
}

bool same_camera(const PinholeCamera& a, const PinholeCamera& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.depth_scale == b.depth_scale &&
         a.distortion == b.distortion;
}

}  // namespace

void write_dataset_manifest(const DatasetManifest& dataset, const fs::path& file) {
  if (dataset.robots.empty()) throw OutputError(file, "a dataset without robots");
  const PinholeCamera& shared = dataset.robots.front().camera;
  std::ostringstream s;
  s << std::setprecision(10) << "# Written by multimesh; format: dataset-format.md\n"
    << "name: \"" << dataset.name << "\"\ncamera:\n";
  write_camera(s, shared, "  ");
  s << "robots:\n";
  for (const RobotRecording& r : dataset.robots) {
    s << "  - id: \"" << r.id << "\"\n    sequence: \"" << r.sequence_dir.string() << "\"\n";
    if (r.odometry) s << "    odometry: \"" << r.odometry->string() << "\"\n";
    if (r.groundtruth) s << "    groundtruth: \"" << r.groundtruth->string() << "\"\n";
    if (!same_camera(r.camera, shared)) {
      s << "    camera:\n";
      write_camera(s, r.camera, "      ");
    }
  }
  if (dataset.loop_closures) s << "loop_closures: \"" << dataset.loop_closures->string() << "\"\n";
  if (dataset.ground_truth_mesh) {
    s << "ground_truth_mesh: \"" << dataset.ground_truth_mesh->string() << "\"\n";
  }
  write_text_file_atomically(file, s.str());
}

}  // namespace mm
