#include "pipeline/workspace.h"

#include "base/stage.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "base/atomic_file.h"
#include "base/error.h"
#include "scene/json_utils.h"
#include "base/content_hash.h"

namespace dage {
namespace fs = std::filesystem;

static std::string Now() {
  const auto t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

Workspace::Workspace(std::string root) : root_(std::move(root)) {
  std::error_code ec;
  fs::create_directories(root_, ec);
  if (ec) Fail(root_, "cannot create workspace folder: " + ec.message(), "choose a writable output folder with -o");
  const std::string mpath = root_ + "/manifest.json";
  if (fs::exists(mpath)) {
    manifest_ = ReadJsonFile(mpath);
    if (!manifest_.is_object()) Fail(mpath, "is not a JSON object", "delete it to start the workspace afresh");
    if (manifest_.contains("manifest_version") && !manifest_["manifest_version"].is_number_integer())
      Fail(mpath, "manifest_version is not an integer", "delete it to start the workspace afresh");
    const int v = manifest_.value("manifest_version", 0);
    if (v > kManifestVersion)
      Fail(mpath, "was written by a newer dage (manifest version " + std::to_string(v) + ", this build reads " +
                      std::to_string(kManifestVersion) + ")", "use that dage version or a fresh workspace folder");
    if (!manifest_.contains("stages") || !manifest_["stages"].is_object())
      Fail(mpath, "has no 'stages' object", "delete it to start the workspace afresh");
    // Every field this class reads must have its type, so a damaged manifest is refused here
    // with the file named rather than failing (or worse) deep inside a lookup.
    for (const auto& [stage, st] : manifest_["stages"].items()) {
      const std::string fix = "delete the workspace's manifest.json (every stage then re-runs)";
      if (!st.is_object()) Fail(mpath, "stage '" + stage + "' is not an object", fix);
      for (const char* f : {"status", "key", "finished", "why", "error", "version"})
        if (st.contains(f) && !st[f].is_string() && !(std::string(f) == "version" && st[f].is_number()))
          Fail(mpath, "stage '" + stage + "' field '" + f + "' has the wrong type", fix);
      if (st.contains("outputs")) {
        if (!st["outputs"].is_object()) Fail(mpath, "stage '" + stage + "' outputs is not an object", fix);
        for (const auto& [rel, sum] : st["outputs"].items())
          if (!sum.is_string() || rel.empty() || rel.find("..") != std::string::npos || rel[0] == '/')
            Fail(mpath, "stage '" + stage + "' has a malformed output entry '" + rel + "'", fix);
      }
    }
  } else {
    manifest_ = {{"manifest_version", kManifestVersion}, {"dage_version", DAGE_VERSION}, {"stages", nlohmann::json::object()}};
  }
  if (manifest_.contains("input_hashes") && manifest_["input_hashes"].is_object()) hash_cache_ = FileHashCache(manifest_["input_hashes"]);
  // Probe writability now, so a read-only folder fails before any work.
  const std::string probe = root_ + "/.write-probe";
  try {
    WriteFileAtomically(probe, "ok");
  } catch (const Error&) {
    Fail(root_, "is not writable", "choose a writable output folder with -o");
  }
  fs::remove(probe, ec);
}

void Workspace::Save() {
  manifest_["manifest_version"] = kManifestVersion;
  manifest_["input_hashes"] = hash_cache_.Entries();
  WriteFileAtomically(root_ + "/manifest.json", manifest_.dump(1));
}

bool Workspace::IsUpToDate(const std::string& stage, const std::string& key) const {
  const auto& st = manifest_.at("stages");
  if (!st.contains(stage)) return false;
  const auto& s = st.at(stage);
  if (s.value("key", "") != key) return false;
  if (s.value("status", "") != "done" || !s.contains("outputs")) return false;
  for (const auto& [rel, sum] : s.at("outputs").items()) {
    const std::string p = root_ + "/" + rel;
    std::error_code ec;  // a name the file system cannot even look up is simply not there
    if (!fs::is_regular_file(p, ec) || ec || HashFile(p) != sum.get<std::string>()) return false;
  }
  return true;
}

void Workspace::MarkDone(const std::string& stage, const std::string& key, const nlohmann::json& params, const nlohmann::json& inputs,
                         const std::vector<std::string>& outputs, double seconds, const nlohmann::json& units) {
  nlohmann::json outs = nlohmann::json::object();
  for (const auto& rel : outputs) outs[rel] = HashFile(root_ + "/" + rel);
  manifest_["stages"][stage] = {{"status", "done"}, {"key", key}, {"params", params}, {"inputs", inputs}, {"version", DAGE_VERSION},
                                {"finished", Now()}, {"seconds", seconds}, {"outputs", outs}};
  if (!units.is_null()) manifest_["stages"][stage]["units"] = units;
  Save();
}

void Workspace::MarkSkipped(const std::string& stage, const std::string& why) {
  manifest_["stages"][stage] = {{"status", "skipped"}, {"why", why}, {"version", DAGE_VERSION}, {"outputs", nlohmann::json::object()}};
  Save();
}

void Workspace::MarkFailed(const std::string& stage, const std::string& message) {
  manifest_["stages"][stage] = {{"status", "failed"}, {"error", message}, {"version", DAGE_VERSION}, {"outputs", nlohmann::json::object()}};
  Save();
}

std::string Workspace::OutputDigest(const std::string& stage) const {
  const auto& st = manifest_.at("stages");
  if (!st.contains(stage)) return "";
  const auto& s = st.at(stage);
  return HashBytes(s.value("key", "") + (s.contains("outputs") ? s.at("outputs").dump() : std::string("{}")));
}

std::string Workspace::Status(const std::string& stage) const {
  const auto& st = manifest_.at("stages");
  return st.contains(stage) ? st.at(stage).value("status", "") : "";
}

std::vector<std::string> ListStageFiles(const std::string& root, const std::string& stage) {
  std::vector<std::string> out;
  const fs::path base = fs::path(root) / stage;
  if (!fs::exists(base)) return out;
  for (const auto& e : fs::recursive_directory_iterator(base)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (name.find(".tmp-") != std::string::npos) continue;
    if (e.path().parent_path() == base && name == kStageTimingFile) continue;  // not an output
    out.push_back(fs::relative(e.path(), root).string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace dage
