#pragma once
// A folder of one process's own, on its machine, removed with it: where a process that must not
// write into the run's output (a rank other than 0) keeps what it makes until it is sent.

#include <filesystem>
#include <string>

namespace mm {

class ScratchFolder {
 public:
  /// A new empty folder in the system's temporary folder, "multimesh-<what>-<pid>-XXXXXX"; the
  /// folders a killed process of this kind left there (its pid gone) are removed first.
  /// Throws OutputError if it cannot be made.
  explicit ScratchFolder(const std::string& what);
  ~ScratchFolder();
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace mm
