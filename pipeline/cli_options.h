// The command line of the stage options, made from the options model: every field of every
// section is --Section.field VALUE (COLMAP style); the short flags of earlier releases are
// aliases that rewrite to those names; a JSON config file holds the same sections.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "base/options_model.h"

namespace CLI {
class App;
class Option;
}  // namespace CLI

namespace dage {

struct OptionAlias {
  std::string alias;      // "--mvs-scale"
  std::string canonical;  // "PatchMatch.scale"
  std::string value;      // for a flag alias (takes no value): the value it sets ("" = takes one)
};
const std::vector<OptionAlias>& OptionAliases();

// "--Core.type (--core)": the option's name with its short alias, for messages.
std::string OptionDisplayName(const std::string& canonical);

// Rewrites aliases in argv (from index first on) to their canonical --Section.field forms.
std::vector<std::string> RewriteAliases(const std::vector<std::string>& args, size_t first);

// Collects --Section.field values given on one subcommand; applied after the config file.
class CliOptionValues {
 public:
  void Register(CLI::App* app, const std::vector<OptionSection>& sections);
  // Sets every given value into its field (sections must name the same fields as Register's).
  void Apply(const std::vector<OptionSection>& sections) const;

 private:
  std::map<std::string, std::pair<std::string, CLI::Option*>> values_;  // "Section.field" -> text, option
};

// Reads a JSON config file ({"Section": {"field": value}}) into the sections.
void ApplyConfigFile(const std::string& path, const std::vector<OptionSection>& sections);
// The config file of the current values (what `dage options --json` prints).
nlohmann::json OptionsToJson(const std::vector<OptionSection>& sections);
// `dage options`: every option with its type, default, unit, owning stage, aliases and help.
std::string ListOptions(const std::vector<OptionSection>& sections);

}  // namespace dage
