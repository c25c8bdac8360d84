#pragma once
// What every harness shares. The readers under test take paths, so a harness writes the fuzzer's
// bytes to a file with the name (and extension) the reader expects, in a folder of this process's
// own, and calls the reader on it. An mm::InputError is the right answer to bad bytes; any other
// exception escapes to libFuzzer and is reported as a finding, as is a broken invariant of what a
// reader accepted (a silently wrong result).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "multimesh/data/error.h"

namespace mm::fuzz {

/// This process's scratch folder (created on first use, removed at exit).
const std::filesystem::path& scratch_dir();

/// Writes `size` bytes to `scratch_dir() / name` and returns that path.
std::filesystem::path write_input(const std::string& name, const std::uint8_t* data,
                                  std::size_t size);

/// Aborts with `what` on stderr: a reader returned a result it should have refused.
[[noreturn]] void invariant_broken(const char* what);

/// Runs `read`; swallows only InputError, the readers' documented answer to bad input.
template <typename Read>
void expect_result_or_input_error(Read&& read) {
  try {
    read();
  } catch (const InputError&) {
  }
}

}  // namespace mm::fuzz

#define MM_FUZZ_CHECK(condition) \
  ((condition) ? (void)0 : ::mm::fuzz::invariant_broken(#condition " (" __FILE__ ")"))
