// g2o pose graphs (dataset-format.md): VERTEX_SE3:QUAT and EDGE_SE3:QUAT, one or several files
// read into one graph (the multi-robot sets keep one file per robot, with GTSAM symbol keys).

#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "line_reader.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

constexpr const char* kVertexTag = "VERTEX_SE3:QUAT";
constexpr const char* kEdgeTag = "EDGE_SE3:QUAT";
// Two definitions of one vertex (or of one edge in two files) are the same if every entry of the
// 4x4 pose matrix agrees this closely: the shared files print 6-7 decimals.
constexpr double kSameValueTolerance = 1e-6;

using Origin = G2oOrigin;

Pose parse_pose(const detail::LineReader& reader, const std::vector<std::string_view>& tokens,
                std::size_t first) {
  static const char* const names[] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = reader.finite_number(tokens[first + i], names[i]);
  Pose pose;
  if (!pose_from_tum(v[0], v[1], v[2], v[3], v[4], v[5], v[6], pose)) {
    reader.fail("zero quaternion (qx qy qz qw all 0): not a rotation");
  }
  return pose;
}

bool positive_definite(const Eigen::MatrixXd& m) { return m.llt().info() == Eigen::Success; }

/// The 21 numbers of the upper triangle, row by row, as g2o writes them; (translation, rotation).
/// Sets `dropped_cross_blocks` if the matrix had to be made block-diagonal (see below).
Eigen::Matrix<double, 6, 6> parse_information(const detail::LineReader& reader,
                                              const std::vector<std::string_view>& tokens,
                                              std::size_t first, bool& dropped_cross_blocks) {
  Eigen::Matrix<double, 6, 6> info;
  std::size_t k = first;
  for (int r = 0; r < 6; ++r) {
    for (int c = r; c < 6; ++c) {
      info(r, c) = info(c, r) = reader.finite_number(tokens[k++], "information entry");
    }
  }
  // The back end takes a square root (Cholesky) of it: it must be positive definite.
  dropped_cross_blocks = false;
  if (positive_definite(info)) return info;
  // SE-Sync's cubicle.g2o has 5021 such edges: indefinite as a whole, positive definite in its
  // translation and rotation blocks. SE-Sync reads only those two blocks (its reference optimum
  // is for them), so we do the same rather than refuse a standard benchmark; the caller warns.
  if (positive_definite(info.topLeftCorner<3, 3>()) &&
      positive_definite(info.bottomRightCorner<3, 3>())) {
    info.topRightCorner<3, 3>().setZero();
    info.bottomLeftCorner<3, 3>().setZero();
    dropped_cross_blocks = true;
    return info;
  }
  reader.fail("information matrix is not symmetric positive definite");
}

bool same_pose(const Pose& a, const Pose& b) {
  return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff() <= kSameValueTolerance;
}

bool same_edge(const PoseGraphEdge& a, const PoseGraphEdge& b) {
  return a.from == b.from && a.to == b.to && same_pose(a.measurement, b.measurement) &&
         (a.information - b.information).cwiseAbs().maxCoeff() <=
             kSameValueTolerance * std::max(1.0, a.information.cwiseAbs().maxCoeff());
}

/// Reads files one after the other into one graph, remembering where each item came from so that
/// errors found only at the end (an edge to a vertex no file defines) still name a file and line.
}  // namespace

// An inter-robot edge appears in both robots' files: the copy from another file is the same
// measurement, not a second one, and is dropped. Repeats within one file are kept (two sensors
// can measure the same pair). Each kept edge can absorb one copy per other file: a file that
// repeats a measurement twice has two copies, matching two kept edges, not one.
bool G2oEdgeCopies::keep(const PoseGraphEdge& edge, G2oOrigin origin) {
  std::vector<std::size_t>& same_pair = kept_of_pair_[{edge.from, edge.to}];
  for (std::size_t k : same_pair) {
    Kept& kept = kept_[k];
    if (kept.origin.file != origin.file && kept.absorbed_files.count(origin.file) == 0 &&
        same_edge(kept.edge, edge)) {
      kept.absorbed_files.insert(origin.file);
      return false;
    }
  }
  same_pair.push_back(kept_.size());
  kept_.push_back({edge, origin, {}});
  return true;
}

namespace {

/// Reads files one after the other into one graph, remembering where each item came from so that
/// errors found only at the end (an edge to a vertex no file defines) still name a file and line.
class G2oReader {
 public:
  explicit G2oReader(const std::vector<fs::path>& files) : files_(files) {}

  PoseGraph read() {
    for (std::size_t f = 0; f < files_.size(); ++f) read_file(f);
    check_edge_vertices();
    return std::move(graph_);
  }

  /// Only the files `mine`; edges may name vertices that these files do not define.
  PoseGraphShare read_share(const std::vector<std::size_t>& mine) {
    for (std::size_t f : mine) {
      if (f >= files_.size()) throw std::invalid_argument("read_g2o_share: no such file index");
      read_file(f);
    }
    return {std::move(graph_.vertices), std::move(graph_.edges), std::move(edge_origin_)};
  }

 private:
  void read_file(std::size_t f) {
    detail::LineReader reader(files_[f]);
    std::vector<std::string_view> tokens;
    while (reader.next(tokens)) {
      const Origin origin{f, reader.line_number()};
      if (tokens[0] == kVertexTag) {
        if (tokens.size() != 9) reader.fail(field_count_message(kVertexTag, 9, tokens.size()));
        add_vertex(reader, reader.unsigned_integer(tokens[1], "vertex id"),
                   parse_pose(reader, tokens, 2), origin);
      } else if (tokens[0] == kEdgeTag) {
        if (tokens.size() != 31) reader.fail(field_count_message(kEdgeTag, 31, tokens.size()));
        PoseGraphEdge edge;
        edge.from = reader.unsigned_integer(tokens[1], "edge's first vertex id");
        edge.to = reader.unsigned_integer(tokens[2], "edge's second vertex id");
        edge.measurement = parse_pose(reader, tokens, 3);
        bool dropped = false;
        edge.information = parse_information(reader, tokens, 10, dropped);
        if (dropped && cross_blocks_dropped_++ == 0) first_dropped_line_ = reader.line_number();
        edge.kind = classify_edge(edge.from, edge.to);
        add_edge(std::move(edge), origin);
      } else {
        warn_skipped_tag(reader, std::string(tokens[0]));
      }
    }
    if (cross_blocks_dropped_ > 0) {
      spdlog::warn(
          "{}:{}: {} edges have an indefinite information matrix with positive definite "
          "translation and rotation blocks; their cross blocks were dropped (as SE-Sync reads "
          "them)",
          files_[f].string(), first_dropped_line_, cross_blocks_dropped_);
    }
    cross_blocks_dropped_ = 0;
  }

  static std::string field_count_message(const char* tag, std::size_t expected, std::size_t found) {
    return std::string(tag) + " line must have " + std::to_string(expected) + " fields, found " +
           std::to_string(found);
  }

  // g2o and GTSAM skip what they do not read (FIX, VERTEX_SE2, landmarks, ...); so do we, saying
  // so once per tag rather than once per line.
  void warn_skipped_tag(const detail::LineReader& reader, const std::string& tag) {
    if (!warned_tags_.insert(tag).second) return;
    spdlog::warn("{}:{}: skipping '{}' lines (only {} and {} are read)", reader.file().string(),
                 reader.line_number(), tag, kVertexTag, kEdgeTag);
  }

  void add_vertex(const detail::LineReader& reader, Key id, const Pose& pose, Origin origin) {
    const auto [it, inserted] = graph_.vertices.emplace(id, pose);
    if (inserted) {
      vertex_origin_[id] = origin;
      return;
    }
    if (!same_pose(it->second, pose)) {
      const Origin first = vertex_origin_[id];
      reader.fail("vertex " + std::to_string(id) + " was defined differently at " +
                  files_[first.file].string() + ":" + std::to_string(first.line));
    }
  }

  void add_edge(PoseGraphEdge edge, Origin origin) {
    if (!copies_.keep(edge, origin)) return;
    graph_.edges.push_back(std::move(edge));
    edge_origin_.push_back(origin);
  }

  void check_edge_vertices() const {
    for (std::size_t e = 0; e < graph_.edges.size(); ++e) {
      for (Key id : {graph_.edges[e].from, graph_.edges[e].to}) {
        if (graph_.vertices.count(id) == 0) {
          const Origin o = edge_origin_[e];
          throw InputError(files_[o.file], o.line,
                           "edge to vertex " + std::to_string(id) + ", which no file defines");
        }
      }
    }
  }

  const std::vector<fs::path>& files_;
  PoseGraph graph_;
  std::map<Key, Origin> vertex_origin_;
  std::vector<Origin> edge_origin_;
  G2oEdgeCopies copies_;
  std::set<std::string> warned_tags_;
  std::size_t cross_blocks_dropped_ = 0;  // in the current file
  std::size_t first_dropped_line_ = 0;
};

}  // namespace

PoseGraph read_g2o(const std::vector<fs::path>& files) {
  if (files.empty()) throw InputError("read_g2o: no g2o file given");
  return G2oReader(files).read();
}

PoseGraphShare read_g2o_share(const std::vector<fs::path>& files,
                              const std::vector<std::size_t>& mine) {
  return G2oReader(files).read_share(mine);
}

PoseGraphShare merge_edge_copies(PoseGraphShare share) {
  std::vector<std::size_t> order(share.edges.size());
  for (std::size_t e = 0; e < order.size(); ++e) order[e] = e;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return read_before(share.origins[a], share.origins[b]);
  });
  PoseGraphShare merged;
  merged.vertices = std::move(share.vertices);
  G2oEdgeCopies copies;
  for (std::size_t e : order) {
    if (!copies.keep(share.edges[e], share.origins[e])) continue;
    merged.edges.push_back(share.edges[e]);
    merged.origins.push_back(share.origins[e]);
  }
  return merged;
}

std::vector<fs::path> write_g2o_per_robot(const fs::path& folder, const PoseGraph& graph) {
  std::map<char, PoseGraph> parts;
  for (const auto& [key, pose] : graph.vertices) parts[key_robot(key)].vertices.emplace(key, pose);
  for (const PoseGraphEdge& edge : graph.edges) parts[key_robot(edge.from)].edges.push_back(edge);
  std::vector<fs::path> files;
  for (const auto& [robot, part] : parts) {
    const bool printable = robot >= 33 && robot < 127 && robot != '/' && robot != '.';
    const std::string name =
        printable ? std::string(1, robot) : std::to_string(static_cast<unsigned char>(robot));
    files.push_back(folder / (name + ".g2o"));
    write_g2o(files.back(), part);
  }
  return files;
}

void write_g2o(const fs::path& file, const PoseGraph& graph) {
  std::string text;
  char buffer[1024];
  for (const auto& [id, pose] : graph.vertices) {
    const Eigen::Vector3d t = pose.translation();
    const Eigen::Quaterniond q(pose.linear());
    // %.17g: every double reads back bit for bit, so an optimised graph loses nothing.
    std::snprintf(buffer, sizeof buffer, "%s %llu %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                  kVertexTag, static_cast<unsigned long long>(id), t.x(), t.y(), t.z(), q.x(),
                  q.y(), q.z(), q.w());
    text += buffer;
  }
  for (const PoseGraphEdge& edge : graph.edges) {
    const Eigen::Vector3d t = edge.measurement.translation();
    const Eigen::Quaterniond q(edge.measurement.linear());
    int n = std::snprintf(
        buffer, sizeof buffer, "%s %llu %llu %.17g %.17g %.17g %.17g %.17g %.17g %.17g", kEdgeTag,
        static_cast<unsigned long long>(edge.from), static_cast<unsigned long long>(edge.to), t.x(),
        t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    for (int r = 0; r < 6; ++r) {
      for (int c = r; c < 6; ++c) {
        n += std::snprintf(buffer + n, sizeof buffer - n, " %.17g", edge.information(r, c));
      }
    }
    text.append(buffer, std::size_t(n));
    text += '\n';
  }
  write_text_file_atomically(file, text);
}

}  // namespace mm
