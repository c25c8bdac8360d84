// The run config YAML (`multimesh run --config`). What it accepts must survive the round trip
// config_to_yaml -> load_config unchanged (config.h promises it: a run's effective config is kept
// in OUT and read back).

#include "fuzz_input.h"
#include "multimesh/data/io.h"
#include "multimesh/pipeline/config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("config.yaml", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const std::string yaml = mm::pipeline::config_to_yaml(mm::pipeline::load_config(file));
    const auto written = mm::fuzz::write_input(
        "effective.yaml", reinterpret_cast<const std::uint8_t*>(yaml.data()), yaml.size());
    MM_FUZZ_CHECK(mm::pipeline::config_to_yaml(mm::pipeline::load_config(written)) == yaml);
  });
  return 0;
}
