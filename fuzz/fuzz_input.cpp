#include "fuzz_input.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <system_error>

namespace mm::fuzz {
namespace fs = std::filesystem;

namespace {

class ScratchDir {
 public:
  ScratchDir() : path_(fs::temp_directory_path() / ("mm_fuzz_" + std::to_string(getpid()))) {
    fs::create_directories(path_);
    // Readers warn about unknown keys and skipped tags; at a million inputs that is only noise.
    spdlog::set_level(spdlog::level::off);
  }
  ~ScratchDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

}  // namespace

const fs::path& scratch_dir() {
  static const ScratchDir dir;
  return dir.path();
}

fs::path write_input(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const fs::path file = scratch_dir() / name;
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write the input file %s\n", file.c_str());
    std::abort();
  }
  return file;
}

void invariant_broken(const char* what) {
  std::fprintf(stderr, "fuzz: a reader accepted input that breaks: %s\n", what);
  std::abort();
}

}  // namespace mm::fuzz
