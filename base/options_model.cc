#include "base/options_model.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "base/error.h"

namespace dage {

namespace {
template <class... Ts>
struct Overloaded : Ts... { using Ts::operator()...; };
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

bool ParseBool(const std::string& s, bool* out) {
  if (s == "1" || s == "true" || s == "yes" || s == "on") { *out = true; return true; }
  if (s == "0" || s == "false" || s == "no" || s == "off") { *out = false; return true; }
  return false;
}

template <class Int>
bool ParseInt(const std::string& s, Int* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno || *end != '\0') return false;
  if (v < (long long)std::numeric_limits<Int>::min() || v > (long long)std::numeric_limits<Int>::max()) return false;
  *out = Int(v);
  return true;
}
}  // namespace

std::vector<std::string> OptionField::Choices() const {
  std::vector<std::string> out;
  if (unit.find('|') == std::string::npos) return out;
  size_t start = 0;
  while (true) {
    const size_t bar = unit.find('|', start);
    out.push_back(unit.substr(start, bar == std::string::npos ? std::string::npos : bar - start));
    if (bar == std::string::npos) break;
    start = bar + 1;
  }
  return out;
}

std::string OptionField::TypeName() const {
  return std::visit(Overloaded{[](bool*) { return "bool"; }, [](int*) { return "int"; }, [](long long*) { return "int64"; },
                               [](uint32_t*) { return "uint32"; }, [](double*) { return "float"; }, [](std::string*) { return "string"; }},
                    ref);
}

nlohmann::json OptionField::Get() const {
  return std::visit([](auto* p) { return nlohmann::json(*p); }, ref);
}

void OptionField::Set(const nlohmann::json& v, const std::string& where) const {
  const std::string fix = "give a " + TypeName() + (unit.empty() ? "" : " (" + unit + ")");
  std::visit(Overloaded{
                 [&](bool* p) {
                   if (!v.is_boolean()) Fail(where, "expects true or false", fix);
                   *p = v.get<bool>();
                 },
                 [&](int* p) {
                   if (!v.is_number_integer()) Fail(where, "expects a whole number", fix);
                   const long long x = v.get<long long>();
                   if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max()) Fail(where, "is out of range", fix);
                   *p = int(x);
                 },
                 [&](long long* p) {
                   if (!v.is_number_integer()) Fail(where, "expects a whole number", fix);
                   *p = v.get<long long>();
                 },
                 [&](uint32_t* p) {
                   if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > 0xffffffffLL)
                     Fail(where, "expects a whole number from 0 to 4294967295", fix);
                   *p = uint32_t(v.get<long long>());
                 },
                 [&](double* p) {
                   if (!v.is_number()) Fail(where, "expects a number", fix);
                   const double x = v.get<double>();
                   if (!std::isfinite(x)) Fail(where, "is not finite", fix);
                   *p = x;
                 },
                 [&](std::string* p) {
                   if (!v.is_string()) Fail(where, "expects a string", fix);
                   *p = v.get<std::string>();
                 }},
             ref);
  CheckChoice(*this, where);
}

void OptionField::SetFromText(const std::string& s, const std::string& where) const {
  const std::string fix = "give a " + TypeName() + (unit.empty() ? "" : " (" + unit + ")");
  std::visit(Overloaded{
                 [&](bool* p) {
                   if (!ParseBool(s, p)) Fail(where, "expects true or false, got '" + s + "'", fix);
                 },
                 [&](int* p) {
                   if (!ParseInt(s, p)) Fail(where, "expects a whole number, got '" + s + "'", fix);
                 },
                 [&](long long* p) {
                   if (!ParseInt(s, p)) Fail(where, "expects a whole number, got '" + s + "'", fix);
                 },
                 [&](uint32_t* p) {
                   if (!ParseInt(s, p)) Fail(where, "expects a whole number from 0 to 4294967295, got '" + s + "'", fix);
                 },
                 [&](double* p) {
                   char* end = nullptr;
                   errno = 0;
                   const double x = std::strtod(s.c_str(), &end);
                   if (s.empty() || errno || *end != '\0' || !std::isfinite(x)) Fail(where, "expects a finite number, got '" + s + "'", fix);
                   *p = x;
                 },
                 [&](std::string* p) { *p = s; }},
             ref);
  CheckChoice(*this, where);
}

void CheckChoice(const OptionField& f, const std::string& option_name) {
  const auto choices = f.Choices();
  if (choices.empty()) return;
  const std::string* s = std::get_if<std::string*>(&f.ref) ? *std::get_if<std::string*>(&f.ref) : nullptr;
  if (!s) return;
  for (const auto& c : choices)
    if (c == *s) return;
  Fail(option_name, "unknown value '" + *s + "'", "use one of " + f.unit);
}

nlohmann::json OptionSection::ToJson() const {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& f : fields) j[f.name] = f.Get();
  return j;
}

void OptionSection::FromJson(const nlohmann::json& j, const std::string& where) const {
  if (!j.is_object()) Fail(where, "section '" + name + "' is not an object", "write it as {\"field\": value, ...}");
  for (const auto& [key, value] : j.items()) {
    const OptionField* field = nullptr;
    for (const auto& f : fields)
      if (f.name == key) field = &f;
    if (!field) Fail(where, "unknown option '" + name + "." + key + "'", "see `dage options` for the names");
    field->Set(value, where + ": " + name + "." + key);
  }
}

}  // namespace dage
