#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <fstream>
#include <string_view>
#include <system_error>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

// A temporary's name says whose it is, `.<name>.tmp.<pid>.<n>`: the process id keeps writers in
// different processes apart, the counter threads of one process.
std::string temporary_prefix(const fs::path& file) {
  return "." + file.filename().string() + ".tmp.";
}

fs::path temporary_name_beside(const fs::path& file) {
  static std::atomic<unsigned long> counter{0};
  return file.parent_path() /
         (temporary_prefix(file) + std::to_string(getpid()) + "." + std::to_string(counter++));
}

bool process_is_gone(std::string_view pid_text) {
  long pid = 0;
  const auto [end, ec] = std::from_chars(pid_text.data(), pid_text.data() + pid_text.size(), pid);
  const char* const stop = pid_text.data() + pid_text.size();
  if (ec != std::errc() || end == stop || *end != '.' || pid <= 0 || pid == getpid()) return false;
  return kill(pid_t(pid), 0) == -1 && errno == ESRCH;
}

// A process killed while writing `file` (SIGKILL, power cut) leaves its temporary behind; the next
// write of the same file removes those of writers that no longer run, so a rerun into the same
// folder leaves no partial file of an earlier run. Live writers' temporaries are never touched.
void remove_stale_temporaries(const fs::path& file) {
  const fs::path dir = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  const std::string prefix = temporary_prefix(file);
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    if (!process_is_gone(std::string_view(name).substr(prefix.size()))) continue;
    std::error_code ignored;
    fs::remove(it->path(), ignored);
  }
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
  remove_stale_temporaries(file);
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
