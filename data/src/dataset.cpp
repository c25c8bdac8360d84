// dataset.yaml (dataset-format.md): the camera, the robots and the optional files of a dataset.

#include "multimesh/data/dataset.h"

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cmath>
#include <set>
#include <string>

#include "multimesh/data/error.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

constexpr const char* kManifestName = "dataset.yaml";

/// Reading context: the manifest's path for messages and its folder for relative paths.
struct Manifest {
  fs::path file;
  fs::path dir;

  [[noreturn]] void fail(const YAML::Node& where, const std::string& message) const {
    // yaml-cpp's marks are 0-based and -1 when unknown (a node built, not parsed).
    const int line = where.IsDefined() ? where.Mark().line : -1;
    if (line >= 0) throw InputError(file, std::size_t(line) + 1, message);
    throw InputError(file, message);
  }
  void warn_unknown_keys(const YAML::Node& map, const std::set<std::string>& known,
                         const std::string& block) const {
    for (const auto& entry : map) {
      const std::string key = entry.first.Scalar();
      if (known.count(key) == 0) {
        spdlog::warn("{}:{}: unknown key '{}'{} ignored", file.string(),
                     entry.first.Mark().line + 1, key, block.empty() ? "" : " in " + block);
      }
    }
  }
};

double read_number(const Manifest& m, const YAML::Node& node, const std::string& key) {
  double value = 0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, value)) {
    m.fail(node, "camera: '" + key + "' is not a number" +
                     (node.IsScalar() ? ": '" + node.Scalar() + "'" : std::string()));
  }
  if (!std::isfinite(value)) m.fail(node, "camera: '" + key + "' is not finite");
  return value;
}

/// The optional `distortion: [k1, k2, p1, p2, k3]` (OpenCV's model); zeros where it is absent.
std::array<double, 5> read_distortion(const Manifest& m, const YAML::Node& node) {
  std::array<double, 5> coefficients{};
  if (!node.IsDefined() || node.IsNull()) return coefficients;
  if (!node.IsSequence() || node.size() != coefficients.size()) {
    m.fail(node, "camera: 'distortion' must be a list of 5 numbers [k1, k2, p1, p2, k3]");
  }
  for (std::size_t k = 0; k < coefficients.size(); ++k) {
    coefficients[k] = read_number(m, node[k], "distortion");
  }
  return coefficients;
}

/// A robot's own camera key if it gives one, else the dataset's; undefined if neither has it.
YAML::Node camera_key(const YAML::Node& shared, const YAML::Node& own, const std::string& key) {
  if (own.IsDefined() && own[key]) return own[key];
  if (shared.IsDefined() && shared[key]) return shared[key];
  return YAML::Node(YAML::NodeType::Undefined);
}

/// `shared` is the dataset's camera block (may be undefined); `own` a robot's override, whose keys
/// replace the shared ones one by one, so a robot may give only what differs.
PinholeCamera read_camera(const Manifest& m, const YAML::Node& shared, const YAML::Node& own,
                          const YAML::Node& robot_entry, const std::string& robot) {
  static const std::set<std::string> keys = {"width", "height", "fx",          "fy",
                                             "cx",    "cy",     "depth_scale", "distortion"};
  for (const YAML::Node* block : {&shared, &own}) {
    if (!block->IsDefined()) continue;
    if (!block->IsMap()) m.fail(*block, "'camera' must be a map of numbers");
    m.warn_unknown_keys(*block, keys, "camera");
  }
  const YAML::Node& block = own.IsDefined() ? own : shared.IsDefined() ? shared : robot_entry;
  auto number = [&](const std::string& key, bool must_be_positive) {
    const YAML::Node node = camera_key(shared, own, key);
    if (!node.IsDefined()) {
      m.fail(block, "camera of robot '" + robot + "': missing key '" + key + "'");
    }
    const double value = read_number(m, node, key);
    if (must_be_positive && !(value > 0)) m.fail(node, "camera: '" + key + "' must be positive");
    return value;
  };
  auto pixels = [&](const std::string& key) {
    const double value = number(key, true);
    if (value != std::floor(value) || value > 1e6) {
      m.fail(camera_key(shared, own, key),
             "camera: '" + key + "' must be a whole number of pixels");
    }
    return static_cast<int>(value);
  };
  PinholeCamera camera;
  camera.width = pixels("width");
  camera.height = pixels("height");
  camera.fx = number("fx", true);
  camera.fy = number("fy", true);
  camera.cx = number("cx", false);
  camera.cy = number("cy", false);
  camera.depth_scale = number("depth_scale", true);
  camera.distortion = read_distortion(m, camera_key(shared, own, "distortion"));
  return camera;
}

/// A path relative to the manifest's folder, made absolute; the file or folder must exist.
fs::path read_path(const Manifest& m, const YAML::Node& node, const std::string& key, bool folder) {
  if (!node.IsScalar() || node.Scalar().empty()) m.fail(node, "'" + key + "' must be a path");
  const fs::path path = fs::absolute(m.dir / node.Scalar()).lexically_normal();
  std::error_code ec;
  const bool ok = folder ? fs::is_directory(path, ec) : fs::is_regular_file(path, ec);
  if (!ok) {
    m.fail(node, "'" + key + "': " + (folder ? "folder " : "file ") + path.string() + " not found");
  }
  return path;
}

std::optional<fs::path> read_optional_path(const Manifest& m, const YAML::Node& map,
                                           const std::string& key) {
  const YAML::Node node = map[key];
  if (!node || node.IsNull()) return std::nullopt;
  return read_path(m, node, key, false);
}

RobotRecording read_robot(const Manifest& m, const YAML::Node& entry, const YAML::Node& camera) {
  if (!entry.IsMap())
    m.fail(entry, "each entry of 'robots' must be a map with 'id' and 'sequence'");
  m.warn_unknown_keys(entry, {"id", "sequence", "odometry", "groundtruth", "camera"}, "robot");
  const YAML::Node id = entry["id"];
  // Scalar() is the text as written, so `id: 0` and `id: "0"` both give "0".
  if (!id || !id.IsScalar() || id.Scalar().empty()) m.fail(entry, "robot without an 'id'");
  RobotRecording robot;
  robot.id = id.Scalar();
  // loop_closures.txt names robots by id between blanks, and '#' starts a comment there.
  if (robot.id.find_first_of(" \t\r\n#") != std::string::npos) {
    m.fail(id, "robot id '" + robot.id + "' must not contain blanks or '#'");
  }
  if (!entry["sequence"]) m.fail(entry, "robot '" + robot.id + "' has no 'sequence' folder");
  robot.sequence_dir = read_path(m, entry["sequence"], "sequence", true);
  robot.odometry = read_optional_path(m, entry, "odometry");
  robot.groundtruth = read_optional_path(m, entry, "groundtruth");
  if (!camera.IsDefined() && !entry["camera"]) {
    m.fail(entry,
           "robot '" + robot.id + "' has no 'camera' and the dataset has no shared 'camera'");
  }
  robot.camera = read_camera(m, camera, entry["camera"], entry, robot.id);
  return robot;
}

YAML::Node parse_manifest(const Manifest& m) {
  try {
    return YAML::LoadFile(m.file.string());
  } catch (const YAML::BadFile&) {
    throw InputError(m.file, "cannot open the manifest for reading");
  } catch (const YAML::Exception& e) {
    if (e.mark.is_null()) throw InputError(m.file, "YAML error: " + e.msg);
    throw InputError(m.file, std::size_t(e.mark.line) + 1, "YAML syntax error: " + e.msg);
  }
}

fs::path manifest_file_of(const fs::path& dir_or_manifest) {
  std::error_code ec;
  if (fs::is_directory(dir_or_manifest, ec)) {
    const fs::path file = dir_or_manifest / kManifestName;
    if (!fs::is_regular_file(file, ec))
      throw InputError(file, "no dataset manifest in this folder");
    return file;
  }
  if (!fs::is_regular_file(dir_or_manifest, ec)) {
    throw InputError(dir_or_manifest, "no such dataset folder or manifest");
  }
  return dir_or_manifest;
}

}  // namespace

DatasetManifest load_dataset(const fs::path& dir_or_manifest) {
  Manifest m;
  m.file = fs::absolute(manifest_file_of(dir_or_manifest)).lexically_normal();
  m.dir = m.file.parent_path();
  const YAML::Node root = parse_manifest(m);
  if (!root.IsMap()) m.fail(root, "the manifest must be a map with 'camera' and 'robots'");
  m.warn_unknown_keys(root, {"name", "camera", "robots", "loop_closures", "ground_truth_mesh"}, "");

  DatasetManifest dataset;
  dataset.manifest_path = m.file;
  dataset.name =
      root["name"] && root["name"].IsScalar() ? root["name"].Scalar() : m.dir.filename().string();
  const YAML::Node robots = root["robots"];
  if (!robots || !robots.IsSequence() || robots.size() == 0) {
    m.fail(robots ? robots : root, "no robots: 'robots' must be a non-empty list");
  }
  for (const YAML::Node& entry : robots) {
    RobotRecording robot = read_robot(m, entry, root["camera"]);
    for (const RobotRecording& other : dataset.robots) {
      if (other.id == robot.id) m.fail(entry, "robot id '" + robot.id + "' is given twice");
    }
    dataset.robots.push_back(std::move(robot));
  }
  dataset.loop_closures = read_optional_path(m, root, "loop_closures");
  dataset.ground_truth_mesh = read_optional_path(m, root, "ground_truth_mesh");
  return dataset;
}

const RobotRecording& DatasetManifest::robot(const std::string& id) const {
  std::string known;
  for (const RobotRecording& r : robots) {
    if (r.id == id) return r;
    known += (known.empty() ? "'" : ", '") + r.id + "'";
  }
  throw InputError(manifest_path, "no robot with id '" + id + "' (the robots are " + known + ")");
}

}  // namespace mm
