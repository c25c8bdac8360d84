// ScratchFolder: mkdtemp, and remove_all at the end.

#include "multimesh/data/scratch_folder.h"

#include <stdlib.h>

#include <cerrno>
#include <cstring>

#include "multimesh/data/error.h"

namespace mm {
namespace fs = std::filesystem;

ScratchFolder::ScratchFolder(const std::string& what) {
  std::string name = (fs::temp_directory_path() / ("multimesh-" + what + "-XXXXXX")).string();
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
