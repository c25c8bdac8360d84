// `multimesh run --set key=value`: the input is the key, a newline, then the value. An accepted
// value must survive the round trip through the YAML the run writes.

#include <string>

#include "fuzz_input.h"
#include "multimesh/pipeline/config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::size_t newline = text.find('\n');
  if (newline == std::string::npos) return 0;
  const std::string key = text.substr(0, newline);
  const std::string value = text.substr(newline + 1);
  mm::fuzz::expect_result_or_input_error([&] {
    mm::pipeline::PipelineConfig config;
    mm::pipeline::set_config_value(config, key, value);
    const std::string yaml = mm::pipeline::config_to_yaml(config);
    const auto written = mm::fuzz::write_input(
        "effective.yaml", reinterpret_cast<const std::uint8_t*>(yaml.data()), yaml.size());
    // check_config may refuse a value that conflicts with a default (min above max): fine, that is
    // an InputError; what it accepts must read back the same.
    MM_FUZZ_CHECK(mm::pipeline::config_to_yaml(mm::pipeline::load_config(written)) == yaml);
  });
  return 0;
}
