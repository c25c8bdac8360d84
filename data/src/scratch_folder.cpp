// ScratchFolder: mkdtemp, and remove_all at the end. A process killed outright (SIGKILL) cannot
// remove its folder; the name carries its process id, so that the next one to start on the
// machine removes the folders of processes that are gone.

#include "multimesh/data/scratch_folder.h"

#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "multimesh/data/error.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

/// The process id in a scratch folder's name "multimesh-<what>-<pid>-XXXXXX", or 0.
pid_t owner_of(const std::string& name) {
  if (name.rfind("multimesh-", 0) != 0 || name.size() < 8) return 0;
  const std::size_t end = name.size() - 7;  // the '-' before XXXXXX
  if (name[end] != '-') return 0;
  const std::size_t begin = name.rfind('-', end - 1);
  if (begin == std::string::npos) return 0;
  const std::string digits = name.substr(begin + 1, end - begin - 1);
  if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) return 0;
  return static_cast<pid_t>(std::stol(digits));
}

void remove_folders_of_gone_processes(const fs::path& temp) {
  std::error_code ec;
  for (fs::directory_iterator it(temp, ec), end; !ec && it != end; it.increment(ec)) {
    const pid_t pid = owner_of(it->path().filename().string());
    if (pid <= 0 || !it->is_directory(ec)) continue;
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
    std::error_code ignored;
    fs::remove_all(it->path(), ignored);
  }
}

}  // namespace

ScratchFolder::ScratchFolder(const std::string& what) {
  const fs::path temp = fs::temp_directory_path();
  remove_folders_of_gone_processes(temp);
  std::string name =
      (temp / ("multimesh-" + what + "-" + std::to_string(::getpid()) + "-XXXXXX")).string();
  if (::mkdtemp(name.data()) == nullptr) {
    throw OutputError(name, std::string("cannot make a scratch folder: ") + std::strerror(errno));
  }
  path_ = name;
}

ScratchFolder::~ScratchFolder() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

}  // namespace mm
