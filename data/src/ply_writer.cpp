// Binary little-endian PLY: compact, exact for float positions, and read by every mesh tool
// (MeshLab, CloudCompare, Open3D). Written byte by byte so the file is little-endian on any host.

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <type_traits>
#include <vector>

#include "mesh_formats.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm::detail {
namespace fs = std::filesystem;

namespace {

/// Little-endian bytes into a buffer of a fixed size that is written to `out` whenever it fills:
/// a large mesh is not held a second time as one string, and each value costs a store, not a
/// string append (an 85 MB mesh took 0.4 s appended value by value).
class LittleEndianWriter {
 public:
  explicit LittleEndianWriter(std::ofstream& out) : out_(out), buffer_(kBufferBytes) {}
  ~LittleEndianWriter() { flush(); }
  LittleEndianWriter(const LittleEndianWriter&) = delete;
  LittleEndianWriter& operator=(const LittleEndianWriter&) = delete;

  template <typename T>
  void put(T value) {
    static_assert(std::is_trivially_copyable_v<T> && sizeof(T) <= 4);
    if (used_ + sizeof(T) > buffer_.size()) flush();
    using Bits =
        std::conditional_t<sizeof(T) == 1, std::uint8_t,
                           std::conditional_t<sizeof(T) == 2, std::uint16_t, std::uint32_t>>;
    static_assert(sizeof(Bits) == sizeof(T));
    Bits bits;
    std::memcpy(&bits, &value, sizeof(T));
    for (std::size_t i = 0; i < sizeof(T); ++i) {
      buffer_[used_ + i] = static_cast<char>(static_cast<unsigned char>(bits >> (8 * i)));
    }
    used_ += sizeof(T);
  }

  void flush() {
    out_.write(buffer_.data(), std::streamsize(used_));
    used_ = 0;
  }

 private:
  static constexpr std::size_t kBufferBytes = 1 << 20;
  std::ofstream& out_;
  std::vector<char> buffer_;
  std::size_t used_ = 0;
};

std::string ply_header(const TriangleMesh& mesh) {
  std::string h = "ply\nformat binary_little_endian 1.0\ncomment written by multimesh\n";
  h += "element vertex " + std::to_string(mesh.num_vertices()) + "\n";
  h += "property float x\nproperty float y\nproperty float z\n";
  if (mesh.has_normals()) h += "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.has_colors()) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (mesh.has_robot_ids()) h += "property ushort robot_id\n";
  h += "element face " + std::to_string(mesh.num_triangles()) + "\n";
  h += "property list uchar int vertex_indices\nend_header\n";
  return h;
}

void write_ply_body(const TriangleMesh& mesh, std::ofstream& out) {
  LittleEndianWriter body(out);
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    for (int k = 0; k < 3; ++k) body.put(mesh.vertices[i][k]);
    if (mesh.has_normals()) {
      for (int k = 0; k < 3; ++k) body.put(mesh.normals[i][k]);
    }
    if (mesh.has_colors()) {
      for (int k = 0; k < 3; ++k) body.put(mesh.colors[i][k]);
    }
    if (mesh.has_robot_ids()) body.put(mesh.robot_ids[i]);
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    body.put(std::uint8_t{3});
    for (int k = 0; k < 3; ++k) body.put(std::int32_t{t[k]});
  }
}

}  // namespace

void check_mesh_for_writing(const fs::path& file, const TriangleMesh& mesh) {
  const std::size_t n = mesh.num_vertices();
  auto check = [&](bool present, std::size_t size, const char* what) {
    if (present && size != n) {
      throw OutputError(file, std::string("mesh has ") + std::to_string(size) + " " + what +
                                  " for " + std::to_string(n) + " vertices");
    }
  };
  check(mesh.has_normals(), mesh.normals.size(), "normals");
  check(mesh.has_colors(), mesh.colors.size(), "colours");
  check(mesh.has_robot_ids(), mesh.robot_ids.size(), "robot ids");
  if (n > std::size_t(INT32_MAX)) throw OutputError(file, "too many vertices for 32-bit indices");
  for (std::size_t f = 0; f < mesh.num_triangles(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.triangles[f][k];
      if (index < 0 || std::size_t(index) >= n) {
        throw OutputError(file, "triangle " + std::to_string(f) + " names vertex " +
                                    std::to_string(index) + " of " + std::to_string(n));
      }
    }
  }
}

void write_ply(const fs::path& file, const TriangleMesh& mesh) {
  const std::string header = ply_header(mesh);
  write_file_atomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(header.data(), std::streamsize(header.size()));
    write_ply_body(mesh, out);
    out.close();
    if (!out) throw OutputError(file, "write failed (disk full or no permission?)");
  });
}

}  // namespace mm::detail
