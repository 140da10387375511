#include "pipeline/cli_options.h"

#include <CLI/CLI.hpp>
#include <sstream>

#include "base/error.h"
#include "scene/json_utils.h"

namespace dage {

const std::vector<OptionAlias>& OptionAliases() {
  static const std::vector<OptionAlias> kAliases = {
      {"--every", "Ingest.every", ""},
      {"--glob", "Ingest.glob", ""},
      {"--max-frames", "Ingest.max_frames", ""},
      {"--max-pixels", "Ingest.max_pixels", ""},
      {"--skip-bad", "Ingest.skip_bad", "true"},
      {"--camera", "Ingest.camera", ""},
      {"--core", "Core.type", ""},
      {"--intrinsics", "Core.intrinsics", ""},
      {"--max-features", "Features.max_features", ""},
      {"--sift-contrast", "Features.contrast_threshold", ""},
      {"--min-inliers", "Matching.min_inliers", ""},
      {"--matching", "Matching.mode", ""},
      {"--window", "Matching.sequential_window", ""},
      {"--fixed-principal-point", "Mapper.refine_principal_point", "false"},
      {"--sparse-only", "Classical.dense", "false"},
      {"--mvs-scale", "PatchMatch.scale", ""},
      {"--mvs-min-views", "PatchMatch.geom_min_consistent", ""},
      {"--mvs-rel-depth", "PatchMatch.geom_max_rel_depth", ""},
      {"--mvs-top-k", "PatchMatch.top_k_sources", ""},
      {"--mvs-max-cost", "PatchMatch.ncc_cost_max", ""},
      {"--mvs-iterations", "PatchMatch.iterations", ""},
      {"--mvs-speckle", "PatchMatch.speckle_max_area_px", ""},
      {"--mvs-geom-iterations", "PatchMatch.geom_iterations", ""},
      {"--mvs-levels", "PatchMatch.coarse_levels", ""},
      {"--depth-prior", "PatchMatch.depth_prior", ""},
      {"--weights", "Dage.weights", ""},
      {"--config", "Dage.config", ""},
      {"--section", "Dage.section", ""},
      {"--hr-tokens", "Dage.hr_tokens", ""},
      {"--device", "Dage.device", ""},
      {"--chunk", "Chunks.size", ""},
      {"--overlap", "Chunks.overlap", ""},
      {"--max-memory", "Chunks.max_memory_gib", ""},
      {"--no-loops", "Chunks.loops", "false"},
      {"--refine", "Refine.enabled", "true"},
      {"--refine-focal", "Refine.refine_focal", "true"},
      {"--free-scale", "Refine.free_scale", "true"},
      {"--conf", "Fuse.conf_threshold", ""},
      {"--conf-percentile", "Fuse.conf_percentile", ""},
      {"--masks", "Fuse.mask_dir", ""},
      {"--min-views", "Fuse.min_consistent_views", ""},
      {"--icp", "Fuse.icp", "true"},
      {"--voxel", "Fuse.voxel_size_rel", ""},
      {"--mesh", "Mesh.method", ""},
      {"--obj", "Mesh.obj", "true"},
      {"--format", "Export.formats", ""},
      {"--camera-model", "Classical.camera_model", ""},
      {"--max-image-size", "Features.max_image_size", ""},
      {"--refine-intrinsics", "Classical.refine_intrinsics", "true"},
      {"--max-points", "Export.max_points", ""},
      {"--keep-single-view", "Export.keep_single_view", "true"},
      {"--gt", "Eval.gt", ""},
      {"--metric", "Eval.metric", "true"},
      {"--gt-scan", "Eval.gt_scan", ""},
      {"--poses", "Core.poses", ""},
      {"--from-colmap", "Core.poses", ""},
      {"--gt-transform", "Eval.gt_transform", ""},
      {"--crop", "Eval.crop", ""},
      {"--dtu-obs-mask", "Eval.dtu_obs_mask", ""},
      {"--dtu-plane", "Eval.dtu_plane", ""},
      {"--tolerances", "Eval.tolerances", ""},
      {"--tau", "Eval.tnt_tau", ""},
      {"--units", "Eval.units", ""},
  };
  return kAliases;
}

std::vector<std::string> RewriteAliases(const std::vector<std::string>& args, size_t first) {
  std::vector<std::string> out(args.begin(), args.begin() + std::min(first, args.size()));
  for (size_t i = first; i < args.size(); ++i) {
    const std::string& a = args[i];
    const size_t eq = a.find('=');
    const std::string name = a.substr(0, eq);
    const OptionAlias* hit = nullptr;
    for (const auto& al : OptionAliases())
      if (al.alias == name) hit = &al;
    if (!hit) {
      out.push_back(a);
      continue;
    }
    if (!hit->value.empty()) {
      // A flag alias; "--icp=false" may still say otherwise.
      out.push_back("--" + hit->canonical + "=" + (eq == std::string::npos ? hit->value : a.substr(eq + 1)));
    } else if (eq != std::string::npos) {
      out.push_back("--" + hit->canonical + "=" + a.substr(eq + 1));
    } else {
      out.push_back("--" + hit->canonical);
    }
  }
  return out;
}

void CliOptionValues::Register(CLI::App* app, const std::vector<OptionSection>& sections) {
  for (const auto& sec : sections)
    for (const auto& f : sec.fields) {
      const std::string key = sec.name + "." + f.name;
      std::string help = f.help;
      if (!f.unit.empty() && f.Choices().empty()) help += " [" + f.unit + "]";
      auto* o = app->add_option("--" + key, values_[key].first, help);
      values_[key].second = o;
      o->type_name(f.Choices().empty() ? f.TypeName() : f.unit);
      o->default_str(f.Get().is_string() ? f.Get().get<std::string>() : f.Get().dump());
      o->group(sec.name + " (" + sec.stage + " stage)");
    }
}

void CliOptionValues::Apply(const std::vector<OptionSection>& sections) const {
  for (const auto& sec : sections)
    for (const auto& f : sec.fields) {
      const std::string key = sec.name + "." + f.name;
      const auto it = values_.find(key);
      if (it == values_.end() || it->second.second->count() == 0) continue;
      f.SetFromText(it->second.first, OptionDisplayName(key));
    }
}

std::string OptionDisplayName(const std::string& canonical) {
  std::string name = "--" + canonical;
  for (const auto& al : OptionAliases())
    if (al.canonical == canonical) name += " (" + al.alias + ")";
  return name;
}

void ApplyConfigFile(const std::string& path, const std::vector<OptionSection>& sections) {
  const nlohmann::json j = ReadJsonFile(path);
  if (!j.is_object()) Fail(path, "is not a JSON object of option sections", "write it as {\"Section\": {\"field\": value}} (dage options --json)");
  for (const auto& [name, values] : j.items()) {
    const OptionSection* sec = nullptr;
    for (const auto& s : sections)
      if (s.name == name) sec = &s;
    if (!sec) Fail(path, "unknown option section '" + name + "'", "see `dage options` for the section names");
    sec->FromJson(values, path);
  }
}

nlohmann::json OptionsToJson(const std::vector<OptionSection>& sections) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& s : sections) j[s.name] = s.ToJson();
  return j;
}

std::string ListOptions(const std::vector<OptionSection>& sections) {
  std::ostringstream s;
  for (const auto& sec : sections) {
    s << sec.name << " (" << sec.stage << " stage)\n";
    for (const auto& f : sec.fields) {
      const nlohmann::json v = f.Get();
      s << "  --" << sec.name << "." << f.name << " <" << (f.Choices().empty() ? f.TypeName() : f.unit) << "> = "
        << (v.is_string() ? "\"" + v.get<std::string>() + "\"" : v.dump());
      if (!f.unit.empty() && f.Choices().empty()) s << " [" << f.unit << "]";
      for (const auto& al : OptionAliases())
        if (al.canonical == sec.name + "." + f.name) s << "  (alias " << al.alias << (al.value.empty() ? "" : " = " + al.value) << ")";
      s << "\n      " << f.help << "\n";
    }
  }
  return s.str();
}

}  // namespace dage
