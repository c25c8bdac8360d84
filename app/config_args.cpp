#include "config_args.h"

#include "multimesh/data/error.h"

namespace mm::app {

void add_config_options(CLI::App& cmd, ConfigArgs& args) {
  cmd.add_option("--config", args.file, "YAML config (keys: --list-config)")
      ->check(CLI::ExistingFile);
  cmd.add_option("--set", args.sets, "Any config value: section.key=value (repeatable)");
  cmd.add_flag("--list-config", args.list,
               "Print the effective config (defaults, --config, --set, flags) as YAML and exit");
  for (ConfigArgs::Flag& flag : args.flags) {
    cmd.add_option(flag.name, flag.text, std::string("config key ") + flag.key);
  }
  for (ConfigArgs::Switch& s : args.switches) {
    cmd.add_flag(s.name, s.given, std::string(s.help) + " (" + s.key + "=" + s.value + ")");
  }
}

pipeline::PipelineConfig build_config(const ConfigArgs& args,
                                      const pipeline::PipelineConfig& base) {
  pipeline::PipelineConfig config = base;
  if (!args.file.empty()) config = pipeline::load_config(args.file, config);
  for (const std::string& s : args.sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) throw InputError("--set " + s + ": expected key=value");
    pipeline::set_config_value(config, s.substr(0, eq), s.substr(eq + 1));
  }
  for (const ConfigArgs::Flag& flag : args.flags) {
    if (flag.text) pipeline::set_config_value(config, flag.key, *flag.text, flag.name);
  }
  for (const ConfigArgs::Switch& s : args.switches) {
    if (s.given) pipeline::set_config_value(config, s.key, s.value, s.name);
  }
  pipeline::check_config(config, "command line");
  return config;
}

}  // namespace mm::app
