#include <fstream>
#include <random>
#include <system_error>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

fs::path temporary_name_beside(const fs::path& file) {
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  const std::string suffix = ".tmp" + std::to_string(rng() % 1000000000ULL);
  return file.parent_path() / ("." + file.filename().string() + suffix);
}

}  // namespace

void write_file_atomically(const fs::path& file,
                           const std::function<void(const fs::path&)>& write) {
  if (!file.parent_path().empty()) {
    std::error_code ec;
    fs::create_directories(file.parent_path(), ec);
    // The message names the file the user asked for, then the folder that failed.
    if (ec) {
      throw OutputError(
          file, "cannot create its folder " + file.parent_path().string() + ": " + ec.message());
    }
  }
  const fs::path tmp = temporary_name_beside(file);
  try {
    write(tmp);
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    // A separate error code: reusing `ec` here would replace the rename's reason in the message.
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw OutputError(file, "cannot move the finished file into place: " + ec.message());
  }
}

void write_text_file_atomically(const fs::path& file, const std::string& contents) {
  write_file_atomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << contents;
    out.close();
    if (!out) throw OutputError(file, "write failed (disk full or no permission?)");
  });
}

}  // namespace mm
