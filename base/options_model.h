// The one options model: every options struct declares its fields once, in a member
//
//   template <class V> void Visit(V&& v) {
//     DAGE_OPTION(max_features, "count", "SIFT keypoints kept per image (strongest first)");
//   }
//
// and everything else is derived from that declaration: the JSON written into the manifest and
// hashed into the stage key, the command line (--Section.field value), the config file
// (--config-file run.json) and the listing of `dage options`. A unit holding '|' lists the only
// accepted values ("poisson|grid"); the unit "path" marks a file or folder whose contents
// (not only its name) belong to the stage key.
#pragma once
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <variant>
#include <vector>

namespace dage {

#define DAGE_OPTION(field, unit, help) v(field, #field, unit, help)

using OptionRef = std::variant<bool*, int*, long long*, uint32_t*, double*, std::string*>;

struct OptionField {
  std::string name;   // field name inside its section ("max_features")
  std::string unit;   // "px", "count", "fraction", "path", "a|b|c", ...
  std::string help;   // one line
  OptionRef ref;

  bool IsPath() const { return unit == "path"; }
  std::vector<std::string> Choices() const;   // from a unit "a|b|c"; empty otherwise
  std::string TypeName() const;               // bool, int, int64, uint32, float, string
  nlohmann::json Get() const;
  // Sets the field from JSON (type-checked); throws dage::Error naming where.
  void Set(const nlohmann::json& value, const std::string& where) const;
  // Sets the field from command-line text; throws dage::Error naming the option.
  void SetFromText(const std::string& text, const std::string& where) const;
};

// The fields of one options struct, in declaration order.
template <class T>
std::vector<OptionField> FieldsOf(T& options) {
  std::vector<OptionField> out;
  options.Visit([&out](auto& field, const char* name, const char* unit, const char* help) {
    out.push_back(OptionField{name, unit, help, OptionRef(&field)});
  });
  return out;
}

// A named group of options (COLMAP's option sections: --Features.max_features) and the stage
// whose key it belongs to.
struct OptionSection {
  std::string name;    // "Features"
  std::string stage;   // "core"
  std::vector<OptionField> fields;

  nlohmann::json ToJson() const;
  // Sets the fields named in j (an object); an unknown name is an error naming where.
  void FromJson(const nlohmann::json& j, const std::string& where) const;
};

template <class T>
OptionSection MakeSection(const std::string& name, const std::string& stage, T& options) {
  return OptionSection{name, stage, FieldsOf(options)};
}

// Checks a value against a field's choices; throws dage::Error naming the option.
void CheckChoice(const OptionField& f, const std::string& option_name);

}  // namespace dage
