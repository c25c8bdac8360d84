#pragma once
// A run config with every key away from its built-in default, made from the key list itself
// (config_to_yaml's text), so that a key added later is covered without editing the tests. Used
// by the config round trips of test_pipeline.cpp and test_cli.cpp: a key that is written but not
// read back, or read under another name, keeps its default and shows up as a difference.

#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/pipeline/config.h"

namespace mm::test {

/// One `key: value  # help` line of config_to_yaml's output, with its dotted key.
struct ConfigLine {
  std::string value;
  std::string help;
};

/// Every value line of `yaml` (as config_to_yaml writes it: two spaces per section level) by
/// dotted key, in file order.
inline std::vector<std::pair<std::string, ConfigLine>> config_lines(const std::string& yaml) {
  std::vector<std::pair<std::string, ConfigLine>> lines;
  std::vector<std::string> sections;
  std::istringstream in(yaml);
  for (std::string line; std::getline(in, line);) {
    const std::size_t indent = line.find_first_not_of(' ');
    if (indent == std::string::npos || line[indent] == '#') continue;
    sections.resize(indent / 2);
    const std::size_t colon = line.find(':');
    const std::string key = line.substr(indent, colon - indent);
    std::string rest = line.substr(colon + 1);
    const std::size_t hash = rest.find("  #");
    const std::string help = hash == std::string::npos ? "" : rest.substr(hash + 3);
    rest = rest.substr(0, hash);
    rest.erase(0, rest.find_first_not_of(' '));
    rest.erase(rest.find_last_not_of(' ') + 1);
    if (rest.empty()) {
      sections.push_back(key);
      continue;
    }
    std::string dotted;
    for (const std::string& s : sections) dotted += s + ".";
    lines.push_back({dotted + key, {rest, help}});
  }
  return lines;
}

/// Values to try instead of `value` (its help lists the choices of an enumeration), in order.
inline std::vector<std::string> other_values(const ConfigLine& line) {
  if (line.value == "true") return {"false"};
  if (line.value == "false") return {"true"};
  const bool integer = line.value.find_first_not_of("0123456789") == std::string::npos;
  if (integer) return {std::to_string(std::stoll(line.value) + 1)};
  if (line.help.find(" | ") != std::string::npos) {
    std::vector<std::string> names;
    std::istringstream choices(line.help);
    for (std::string name; choices >> name;) {
      if (name != "|" && name != line.value) names.push_back(name);
    }
    return names;
  }
  const double v = std::stod(line.value);
  // Shrinking keeps the ordered pairs (min < max depth, voxel <= truncation) and open intervals.
  std::vector<std::string> values;
  for (double candidate : {v * 0.8, v * 1.25, v + 0.5}) {
    std::ostringstream text;
    text.precision(17);
    text << candidate;
    values.push_back(text.str());
  }
  return values;
}

/// The defaults with every key set to another allowed value, except output.ply: kept on, so that
/// a mesh format stays on whatever output.obj becomes.
inline pipeline::PipelineConfig every_key_changed() {
  pipeline::PipelineConfig config;
  const std::string defaults = pipeline::config_to_yaml(config);
  for (const auto& [key, line] : config_lines(defaults)) {
    if (key == "output.ply") continue;
    bool changed = false;
    for (const std::string& value : other_values(line)) {
      try {
        pipeline::PipelineConfig candidate = config;
        pipeline::set_config_value(candidate, key, value);
        if (pipeline::config_to_yaml(candidate) == pipeline::config_to_yaml(config)) continue;
        config = candidate;
        changed = true;
        break;
      } catch (const InputError&) {
        // Out of this key's range: the next candidate.
      }
    }
    if (!changed) throw std::logic_error("no other allowed value found for " + key);
  }
  pipeline::check_config(config, "every_key_changed");
  return config;
}

}  // namespace mm::test
