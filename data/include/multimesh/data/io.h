#pragma once
// File formats: images, trajectories, meshes, pose graphs. Every writer writes to a temporary name
// in the target folder and renames it into place, so a file is written whole or not at all.

#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "multimesh/data/image.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose_graph.h"
#include "multimesh/data/trajectory.h"

namespace mm {

/// 16-bit single-channel PNG; value / depth_scale = metres, 0 = none. Throws InputError on a
/// missing file or wrong bit depth / channel count.
DepthImage read_depth_png(const std::filesystem::path& file, double depth_scale);
void write_depth_png(const std::filesystem::path& file, const DepthImage& depth,
                     double depth_scale);
/// 8-bit PNG or JPEG, converted to RGB.
ColorImage read_color_image(const std::filesystem::path& file);
void write_color_png(const std::filesystem::path& file, const ColorImage& image);

/// TUM trajectory `timestamp tx ty tz qx qy qz qw`. Throws InputError (file:line) on malformed
/// lines, NaN, zero quaternions, unsorted or duplicate timestamps.
Trajectory read_tum_trajectory(const std::filesystem::path& file);
void write_tum_trajectory(const std::filesystem::path& file, const Trajectory& trajectory);

enum class MeshFormat { kPly, kObj };
/// The format named by a file's extension (.ply or .obj); throws InputError otherwise.
MeshFormat mesh_format_of(const std::filesystem::path& file);
/// Binary little-endian PLY (positions, normals, colours, robot ids when present) or OBJ (with
/// vertex colours as the common `v x y z r g b` extension).
void write_mesh(const std::filesystem::path& file, const TriangleMesh& mesh);
/// PLY or OBJ; vertices shared between faces are kept shared. PLY (ascii or binary) is read by our
/// own reader, exactly and in file order, with robot ids; OBJ and any other extension go through
/// assimp (all its meshes merged, vertex order that of first use in the faces).
TriangleMesh read_mesh(const std::filesystem::path& file);

/// g2o VERTEX_SE3:QUAT / EDGE_SE3:QUAT. Several files may be read into one graph (multi-robot
/// sets); vertices that appear in more than one file must agree. Throws InputError (file:line). An
/// edge repeated in another file with the same value (the inter-robot edges of per-robot files) is
/// kept once; repeats within one file are kept. Other tags (FIX, VERTEX_SE2, ...) are skipped with
/// one warning per tag. An information matrix that is indefinite only through its
/// translation-rotation cross block (SE-Sync's cubicle.g2o) is read block-diagonal, like SE-Sync.
PoseGraph read_g2o(const std::vector<std::filesystem::path>& files);
/// Where an edge was read: its file's index in the whole list of files, and its line.
struct G2oOrigin {
  std::size_t file = 0;
  std::size_t line = 0;
};
/// Reading order: by file, then line (the order of read_g2o's edges).
inline bool read_before(const G2oOrigin& a, const G2oOrigin& b) {
  return a.file != b.file ? a.file < b.file : a.line < b.line;
}

/// One process's share of a graph given as several g2o files: what some of the files hold, each
/// edge with where it was read. Its edges may name vertices that only other shares define.
struct PoseGraphShare {
  std::map<Key, Pose> vertices;
  std::vector<PoseGraphEdge> edges;
  std::vector<G2oOrigin> origins;  ///< one per edge
};

/// read_g2o's rule for copies of one measurement: fed edges in reading order, keeps the first and
/// drops a same-valued copy from another file (each kept edge absorbs one copy per other file).
class G2oEdgeCopies {
 public:
  /// False when `edge` is a copy of a kept edge from another file.
  bool keep(const PoseGraphEdge& edge, G2oOrigin origin);

 private:
  struct Kept {
    PoseGraphEdge edge;
    G2oOrigin origin;
    std::set<std::size_t> absorbed_files;
  };
  std::vector<Kept> kept_;
  std::map<std::pair<Key, Key>, std::vector<std::size_t>> kept_of_pair_;
};

/// Reads files[k] for each k in `mine` (indices into the whole list, which the origins keep), as
/// read_g2o reads them, except that edges to vertices these files do not define are kept.
PoseGraphShare read_g2o_share(const std::vector<std::filesystem::path>& files,
                              const std::vector<std::size_t>& mine);

/// Edges gathered from several shares, put in reading order (by origin) and merged as read_g2o
/// merges copies: the shares of every file holding an edge give, together, what read_g2o keeps.
PoseGraphShare merge_edge_copies(PoseGraphShare share);

/// Vertices first, then edges, so any g2o tool can read it.
void write_g2o(const std::filesystem::path& file, const PoseGraph& graph);
/// One file per robot in `folder`, named by the robot's character (its number when not
/// printable): the robot's vertices, then the edges from them (so each edge is written once).
/// Returns the files in robot order: read_g2o of them gives the graph again.
std::vector<std::filesystem::path> write_g2o_per_robot(const std::filesystem::path& folder,
                                                       const PoseGraph& graph);

/// Writes `contents` to `file` through a temporary name and a rename (for JSON reports and the
/// like).
void write_text_file_atomically(const std::filesystem::path& file, const std::string& contents);

/// Calls `write(temporary_path)` and renames the temporary file onto `file` if it returns normally;
/// on an exception the temporary file is removed and the exception goes on. Throws OutputError if
/// the rename fails.
void write_file_atomically(const std::filesystem::path& file,
                           const std::function<void(const std::filesystem::path&)>& write);

}  // namespace mm
