#pragma once
// Errors a user can act on: each names the file (and line or frame) it is about.

#include <filesystem>
#include <stdexcept>
#include <string>

namespace mm {

/// Bad or missing input: a file that cannot be read, a malformed line, an inconsistent manifest.
/// The message names the file and, where there is one, the line or frame, so the user can fix it.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
  InputError(const std::filesystem::path& file, const std::string& message)
      : std::runtime_error(file.string() + ": " + message) {}
  InputError(const std::filesystem::path& file, std::size_t line, const std::string& message)
      : std::runtime_error(file.string() + ":" + std::to_string(line) + ": " + message) {}
};

/// An output that could not be written (disk full, no permission, missing folder).
class OutputError : public std::runtime_error {
 public:
  OutputError(const std::filesystem::path& file, const std::string& message)
      : std::runtime_error(file.string() + ": " + message) {}
};

}  // namespace mm
