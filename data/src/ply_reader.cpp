// PLY reader (ascii, binary little- and big-endian) of our own. Checked against assimp 5.2 on our
// binary PLY: assimp drops the robot_id property of merged maps, and took 7.1 s where this reader
// takes 1.5 s on a 490k-vertex, 977k-triangle mesh (same run). PLY is simple enough to read
// exactly here.

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "mesh_formats.h"
#include "multimesh/data/error.h"

namespace mm::detail {
namespace fs = std::filesystem;

namespace {

enum class Type { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUInt8;
};

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> properties;
};

enum class Encoding { kAscii, kLittleEndian, kBigEndian };

struct Header {
  Encoding encoding = Encoding::kAscii;
  std::vector<Element> elements;
  std::size_t data_offset = 0;  // bytes
  std::size_t lines = 0;        // header lines, for ascii line numbers
};

bool parse_type(const std::string& name, Type& type) {
  static const std::pair<const char*, Type> names[] = {
      {"char", Type::kInt8},      {"int8", Type::kInt8},       {"uchar", Type::kUInt8},
      {"uint8", Type::kUInt8},    {"short", Type::kInt16},     {"int16", Type::kInt16},
      {"ushort", Type::kUInt16},  {"uint16", Type::kUInt16},   {"int", Type::kInt32},
      {"int32", Type::kInt32},    {"uint", Type::kUInt32},     {"uint32", Type::kUInt32},
      {"float", Type::kFloat32},  {"float32", Type::kFloat32}, {"double", Type::kFloat64},
      {"float64", Type::kFloat64}};
  for (const auto& [n, t] : names) {
    if (name == n) {
      type = t;
      return true;
    }
  }
  return false;
}

std::size_t size_of(Type t) {
  switch (t) {
    case Type::kInt8:
    case Type::kUInt8:
      return 1;
    case Type::kInt16:
    case Type::kUInt16:
      return 2;
    case Type::kInt32:
    case Type::kUInt32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 0;
}

Property parse_property(const fs::path& file, std::size_t line, std::istringstream& words) {
  Property p;
  std::string first, second, third;
  words >> first;
  if (first == "list") {
    words >> second >> third >> p.name;
    p.is_list = true;
    if (!parse_type(second, p.count_type) || !parse_type(third, p.type) || p.name.empty()) {
      throw InputError(file, line, "PLY header: bad list property");
    }
  } else {
    words >> p.name;
    if (!parse_type(first, p.type) || p.name.empty()) {
      throw InputError(file, line, "PLY header: bad property (unknown type '" + first + "')");
    }
  }
  return p;
}

Header parse_header(const fs::path& file, const std::string& bytes) {
  Header header;
  std::size_t pos = 0;
  bool saw_format = false;
  while (true) {
    const std::size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) throw InputError(file, "PLY header has no end_header line");
    std::string line = bytes.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    const std::size_t number = ++header.lines;
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (number == 1) {
      if (keyword != "ply") throw InputError(file, 1, "not a PLY file (no 'ply' magic line)");
    } else if (keyword == "format") {
      std::string encoding;
      words >> encoding;
      if (encoding == "ascii") {
        header.encoding = Encoding::kAscii;
      } else if (encoding == "binary_little_endian") {
        header.encoding = Encoding::kLittleEndian;
      } else if (encoding == "binary_big_endian") {
        header.encoding = Encoding::kBigEndian;
      } else {
        throw InputError(file, number, "PLY header: unknown format '" + encoding + "'");
      }
      saw_format = true;
    } else if (keyword == "element") {
      Element e;
      long long count = -1;
      words >> e.name >> count;
      if (e.name.empty() || count < 0) throw InputError(file, number, "PLY header: bad element");
      e.count = std::size_t(count);
      // Every row takes at least a byte: a larger count is a corrupt header, not a reason to
      // allocate gigabytes.
      if (e.count > bytes.size()) {
        throw InputError(file, number, "PLY header: element count exceeds the file's size");
      }
      header.elements.push_back(std::move(e));
    } else if (keyword == "property") {
      if (header.elements.empty()) {
        throw InputError(file, number, "PLY header: property before any element");
      }
      header.elements.back().properties.push_back(parse_property(file, number, words));
    } else if (keyword == "end_header") {
      break;
    } else if (keyword != "comment" && keyword != "obj_info" && !keyword.empty()) {
      throw InputError(file, number, "PLY header: unknown keyword '" + keyword + "'");
    }
  }
  if (!saw_format) throw InputError(file, "PLY header has no format line");
  header.data_offset = pos;
  return header;
}

/// Yields the values of the data section one by one, whatever the encoding.
class ValueSource {
 public:
  ValueSource(const fs::path& file, const std::string& bytes, const Header& header)
      : file_(file),
        bytes_(bytes),
        pos_(header.data_offset),
        encoding_(header.encoding),
        line_(header.lines + 1) {}

  double next(Type type, const char* where) {
    return encoding_ == Encoding::kAscii ? next_ascii(type, where) : next_binary(type, where);
  }

  [[noreturn]] void fail(const std::string& message) const {
    if (encoding_ == Encoding::kAscii) throw InputError(file_, line_, message);
    throw InputError(file_, message);
  }

 private:
  double next_binary(Type type, const char* where) {
    const std::size_t n = size_of(type);
    if (pos_ + n > bytes_.size()) fail(std::string("file ends inside ") + where + " (truncated)");
    unsigned char b[8];
    std::memcpy(b, bytes_.data() + pos_, n);
    pos_ += n;
    std::uint64_t bits = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t shift = encoding_ == Encoding::kLittleEndian ? i : n - 1 - i;
      bits |= std::uint64_t(b[i]) << (8 * shift);
    }
    switch (type) {
      case Type::kInt8:
        return double(std::int8_t(bits));
      case Type::kUInt8:
        return double(std::uint8_t(bits));
      case Type::kInt16:
        return double(std::int16_t(bits));
      case Type::kUInt16:
        return double(std::uint16_t(bits));
      case Type::kInt32:
        return double(std::int32_t(bits));
      case Type::kUInt32:
        return double(std::uint32_t(bits));
      case Type::kFloat32: {
        const std::uint32_t b32 = std::uint32_t(bits);
        float f;
        std::memcpy(&f, &b32, 4);
        return f;
      }
      case Type::kFloat64: {
        double d;
        std::memcpy(&d, &bits, 8);
        return d;
      }
    }
    return 0;
  }

  double next_ascii(Type type, const char* where) {
    while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ == bytes_.size()) fail(std::string("file ends inside ") + where + " (truncated)");
    const char* begin = bytes_.data() + pos_;
    std::size_t len = 0;
    while (pos_ + len < bytes_.size() &&
           !std::isspace(static_cast<unsigned char>(bytes_[pos_ + len]))) {
      ++len;
    }
    pos_ += len;
    double value = 0;
    const auto [end, ec] = std::from_chars(begin, begin + len, value);
    if (ec != std::errc() || end != begin + len) {
      fail(std::string("not a number in ") + where + ": '" + std::string(begin, len) + "'");
    }
    if (type != Type::kFloat32 && type != Type::kFloat64 && value != std::floor(value)) {
      fail(std::string("not an integer in ") + where + ": '" + std::string(begin, len) + "'");
    }
    return value;
  }

  const fs::path& file_;
  const std::string& bytes_;
  std::size_t pos_;
  Encoding encoding_;
  std::size_t line_;
};

/// Where each vertex property goes: an attribute and a component, or nowhere (-1).
struct VertexLayout {
  std::vector<int> slot;  // 0-2 position, 3-5 normal, 6-8 colour, 9 robot id, -1 ignored
  bool normals = false, colors = false, robot_ids = false, float_colors = false;
};

VertexLayout vertex_layout(const fs::path& file, const Element& vertex) {
  static const char* const names[] = {"x",  "y",   "z",     "nx",   "ny",
                                      "nz", "red", "green", "blue", "robot_id"};
  VertexLayout layout;
  int found = 0;  // bit per slot
  for (const Property& p : vertex.properties) {
    int slot = -1;
    for (int s = 0; s < 10; ++s) {
      if (p.name == names[s] && !p.is_list) slot = s;
    }
    if (slot >= 6 && slot <= 8 && (p.type == Type::kFloat32 || p.type == Type::kFloat64)) {
      layout.float_colors = true;  // some writers store colours in 0..1
    }
    if (slot >= 0) found |= 1 << slot;
    layout.slot.push_back(slot);
  }
  if ((found & 7) != 7) throw InputError(file, "PLY vertices have no x, y and z properties");
  layout.normals = (found & (7 << 3)) == (7 << 3);
  layout.colors = (found & (7 << 6)) == (7 << 6);
  layout.robot_ids = (found & (1 << 9)) != 0;
  return layout;
}

void read_vertices(ValueSource& source, const Element& element, const VertexLayout& layout,
                   TriangleMesh& mesh) {
  mesh.vertices.resize(element.count);
  if (layout.normals) mesh.normals.resize(element.count);
  if (layout.colors) mesh.colors.resize(element.count);
  if (layout.robot_ids) mesh.robot_ids.resize(element.count);
  for (std::size_t i = 0; i < element.count; ++i) {
    for (std::size_t k = 0; k < element.properties.size(); ++k) {
      const Property& p = element.properties[k];
      const int slot = layout.slot[k];
      if (p.is_list) {
        const double n = source.next(p.count_type, "a vertex");
        for (double j = 0; j < n; ++j) source.next(p.type, "a vertex");
        continue;
      }
      const double v = source.next(p.type, "a vertex");
      if (slot < 0) continue;
      if (!std::isfinite(v)) source.fail("vertex " + std::to_string(i) + " is not finite");
      // Positions and normals are floats: a double beyond their range would become infinite.
      if (slot < 6 && std::fabs(v) > double(std::numeric_limits<float>::max())) {
        source.fail("vertex " + std::to_string(i) + " is beyond the range of a float");
      }
      if (slot < 3) {
        mesh.vertices[i][slot] = float(v);
      } else if (slot < 6) {
        if (layout.normals) mesh.normals[i][slot - 3] = float(v);
      } else if (slot < 9) {
        const double c = layout.float_colors ? std::lround(std::fmin(std::fmax(v, 0.0), 1.0) * 255)
                                             : std::fmin(std::fmax(v, 0.0), 255.0);
        if (layout.colors) mesh.colors[i][slot - 6] = std::uint8_t(c);
      } else {
        mesh.robot_ids[i] = std::uint16_t(std::fmin(std::fmax(v, 0.0), 65535.0));
      }
    }
  }
}

void read_faces(const fs::path& file, ValueSource& source, const Element& element,
                std::size_t num_vertices, TriangleMesh& mesh) {
  std::vector<int> corners;
  for (std::size_t f = 0; f < element.count; ++f) {
    for (const Property& p : element.properties) {
      const bool indices = p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index");
      const double n = p.is_list ? source.next(p.count_type, "a face") : 1;
      corners.clear();
      for (double j = 0; j < n; ++j) {
        const double v = source.next(p.type, "a face");
        if (!indices) continue;
        if (!(v >= 0 && v < double(num_vertices))) {
          source.fail("face " + std::to_string(f) + " names vertex " + std::to_string(v) +
                      ", the file has " + std::to_string(num_vertices));
        }
        corners.push_back(int(v));
      }
      if (!indices) continue;
      if (corners.size() < 3) {
        throw InputError(file, "face " + std::to_string(f) + " has fewer than 3 vertices");
      }
      // Polygons as a fan: exact for the convex faces mesh tools write.
      for (std::size_t j = 1; j + 1 < corners.size(); ++j) {
        mesh.triangles.emplace_back(corners[0], corners[j], corners[j + 1]);
      }
    }
  }
}

void skip_element(ValueSource& source, const Element& element) {
  for (std::size_t i = 0; i < element.count; ++i) {
    for (const Property& p : element.properties) {
      const double n = p.is_list ? source.next(p.count_type, element.name.c_str()) : 1;
      for (double j = 0; j < n; ++j) source.next(p.type, element.name.c_str());
    }
  }
}

std::string read_whole_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "mesh file not found");
  std::ifstream in(file, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (!in) throw InputError(file, "cannot read the file");
  return buffer.str();
}

}  // namespace

TriangleMesh read_ply(const fs::path& file) {
  const std::string bytes = read_whole_file(file);
  const Header header = parse_header(file, bytes);
  ValueSource source(file, bytes, header);
  TriangleMesh mesh;
  bool saw_vertices = false;
  for (const Element& element : header.elements) {
    if (element.name == "vertex") {
      // A second vertex element would replace the first's positions and leave its other
      // attributes behind (found by fuzzing): one mesh, one vertex element.
      if (saw_vertices) throw InputError(file, "PLY file has more than one vertex element");
      read_vertices(source, element, vertex_layout(file, element), mesh);
      saw_vertices = true;
    } else if (element.name == "face") {
      if (!saw_vertices) throw InputError(file, "PLY faces come before the vertices");
      read_faces(file, source, element, mesh.vertices.size(), mesh);
    } else {
      skip_element(source, element);
    }
  }
  if (!saw_vertices) throw InputError(file, "PLY file has no vertex element");
  return mesh;
}

}  // namespace mm::detail
