#pragma once
// The command lines of the benchmarks: `--name VALUE` pairs.

#include <map>
#include <string>
#include <vector>

namespace mm::bench {

/// The values of `--name VALUE` pairs whose names are in `names`; anything else prints `usage` to
/// stderr and exits with status 2.
std::map<std::string, std::string> parse_value_flags(int argc, char** argv,
                                                     const std::vector<std::string>& names,
                                                     const char* usage);

/// The flag's value as a number, or `fallback` if it was not given.
double flag_or(const std::map<std::string, std::string>& flags, const std::string& name,
               double fallback);

}  // namespace mm::bench
