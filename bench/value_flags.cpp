#include "value_flags.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace mm::bench {

std::map<std::string, std::string> parse_value_flags(int argc, char** argv,
                                                     const std::vector<std::string>& names,
                                                     const char* usage) {
  std::map<std::string, std::string> flags;
  for (int i = 1; i < argc; i += 2) {
    const std::string name = argv[i];
    if (i + 1 >= argc || std::find(names.begin(), names.end(), name) == names.end()) {
      std::fprintf(stderr, "usage: %s\n", usage);
      std::exit(2);
    }
    flags[name] = argv[i + 1];
  }
  return flags;
}

double flag_or(const std::map<std::string, std::string>& flags, const std::string& name,
               double fallback) {
  const auto it = flags.find(name);
  return it == flags.end() ? fallback : std::stod(it->second);
}

}  // namespace mm::bench
