#include "stages/core/dage/net_config.h"

#include <fstream>
#include <nlohmann/json.hpp>

#include "base/error.h"

namespace dage::net {
namespace {

using nlohmann::json;

struct Reader {
  std::string path;
  const json& At(const json& j, const std::string& key, const std::string& where) const {
    if (!j.is_object() || !j.contains(key))
      Fail(path, "config field '" + where + key + "' is missing", "use a network config in the schema of docs/dage.md");
    return j.at(key);
  }
  int Int(const json& j, const std::string& key, const std::string& where) const {
    const json& v = At(j, key, where);
    if (!v.is_number_integer() || v.get<long>() < 0) Fail(path, "config field '" + where + key + "' must be a non-negative integer", "fix the config");
    return v.get<int>();
  }
  double Num(const json& j, const std::string& key, const std::string& where) const {
    const json& v = At(j, key, where);
    if (!v.is_number()) Fail(path, "config field '" + where + key + "' must be a number", "fix the config");
    return v.get<double>();
  }
  // Positive integers (or null -> 0 when nullable); zero_ok for 0-based indices such as taps.
  std::vector<int> Ints(const json& j, const std::string& key, const std::string& where, bool nullable = false, bool zero_ok = false) const {
    const json& v = At(j, key, where);
    if (!v.is_array()) Fail(path, "config field '" + where + key + "' must be a list", "fix the config");
    std::vector<int> out;
    for (const auto& e : v) {
      if (e.is_null() && nullable) out.push_back(0);
      else if (e.is_number_integer() && e.get<long>() >= (zero_ok ? 0 : 1) && e.get<long>() < (1 << 20)) out.push_back(e.get<int>());
      else Fail(path, "config field '" + where + key + "' must hold " + (zero_ok ? "non-negative" : "positive") + " integers", "fix the config");
    }
    return out;
  }
};

VitConfig ReadVit(const Reader& r, const json& j, const std::string& w) {
  VitConfig c;
  c.embed_dim = r.Int(j, "embed_dim", w);
  c.depth = r.Int(j, "depth", w);
  c.num_heads = r.Int(j, "num_heads", w);
  c.mlp_ratio = r.Num(j, "mlp_ratio", w);
  c.ln_eps = r.Num(j, "ln_eps", w);
  c.num_register_tokens = r.Int(j, "num_register_tokens", w);
  c.pos_embed_grid = r.Int(j, "pos_embed_grid", w);
  const json& pe = r.At(j, "pos_embed_resize", w);
  c.pos_antialias = r.At(pe, "antialias", w + "pos_embed_resize.").get<bool>();
  c.pos_offset = r.Num(pe, "offset", w + "pos_embed_resize.");
  if (j.contains("taps")) c.taps = r.Ints(j, "taps", w, false, true);
  if (j.contains("dim_out")) c.dim_out = r.Int(j, "dim_out", w);
  if (c.num_heads == 0 || c.embed_dim % c.num_heads) r.At(json::object(), "num_heads (dividing embed_dim)", w);
  return c;
}

ConvStackConfig ReadStack(const Reader& r, const json& j, const std::string& w) {
  ConvStackConfig c;
  c.dim_in = r.Ints(j, "dim_in", w, true);
  c.dim_res_blocks = r.Ints(j, "dim_res_blocks", w);
  c.num_res_blocks.clear();
  for (const auto& e : r.At(j, "num_res_blocks", w)) c.num_res_blocks.push_back(e.get<int>());
  c.dim_out = r.Ints(j, "dim_out", w, true);
  for (const auto& e : r.At(j, "resamplers", w)) c.resamplers.push_back(e.get<std::string>());
  const size_t L = c.dim_res_blocks.size();
  if (L == 0 || c.dim_in.size() != L || c.num_res_blocks.size() != L || c.dim_out.size() != L || c.resamplers.size() + 1 != L)
    Fail(r.path, "config section '" + w + "' has lists of inconsistent lengths", "give dim_in, dim_res_blocks, num_res_blocks, dim_out one entry per level and resamplers one fewer");
  for (const auto& s : c.resamplers)
    if (s != "conv_transpose" && s != "bilinear" && s != "nearest")
      Fail(r.path, "config section '" + w + "' names resampler '" + s + "'", "use conv_transpose, bilinear or nearest");
  return c;
}

}  // namespace

// The reader proper; LoadNetConfig turns a value of the wrong JSON type anywhere in it (a
// string where a list of integers belongs) into the same one-line error as the checks above.
static NetConfig ReadNetConfig(const std::string& path, const std::string& section) {
  std::ifstream in(path);
  if (!in) Fail(path, "cannot open the network config", "pass --config with a JSON file in the schema of docs/dage.md");
  json root;
  try {
    root = json::parse(in);
  } catch (const std::exception& e) {
    Fail(path, std::string("network config is not valid JSON (") + e.what() + ")", "fix or regenerate the config file");
  }
  Reader r{path};
  if (!root.is_object() || !root.contains(section))
    Fail(path, "config has no section '" + section + "'", "pass --section with one of the file's sections (e.g. tiny or full)");
  const json& s = root.at(section);
  NetConfig c;
  c.section = section;
  c.patch_size = r.Int(s, "patch_size", "");
  for (int i = 0; i < 3; ++i) {
    c.image_mean[i] = r.At(s, "image_mean", "")[i].get<float>();
    c.image_std[i] = r.At(s, "image_std", "")[i].get<float>();
  }
  c.lr_encoder = ReadVit(r, r.At(s, "lr_encoder", ""), "lr_encoder.");
  c.hr_encoder = ReadVit(r, r.At(s, "hr_encoder", ""), "hr_encoder.");
  if (c.hr_encoder.taps.empty() || c.hr_encoder.dim_out == 0)
    Fail(path, "config field 'hr_encoder.taps'/'dim_out' is missing", "give the HR encoder its tapped blocks and projection width");
  for (size_t i = 0; i < c.hr_encoder.taps.size(); ++i) {
    if (c.hr_encoder.taps[i] >= c.hr_encoder.depth) Fail(path, "hr_encoder tap " + std::to_string(c.hr_encoder.taps[i]) + " is beyond its depth", "fix hr_encoder.taps");
    if (i && c.hr_encoder.taps[i] <= c.hr_encoder.taps[i - 1]) Fail(path, "hr_encoder.taps must be strictly increasing", "fix hr_encoder.taps");
  }

  const json& d = r.At(s, "decoder", "");
  c.decoder.depth = r.Int(d, "depth", "decoder.");
  c.decoder.embed_dim = r.Int(d, "embed_dim", "decoder.");
  c.decoder.num_heads = r.Int(d, "num_heads", "decoder.");
  c.decoder.mlp_ratio = r.Num(d, "mlp_ratio", "decoder.");
  c.decoder.ln_eps = r.Num(d, "ln_eps", "decoder.");
  c.decoder.qk_norm_eps = r.Num(d, "qk_norm_eps", "decoder.");
  c.decoder.num_register_tokens = r.Int(d, "num_register_tokens", "decoder.");
  if (c.decoder.depth < 2) Fail(path, "decoder.depth must be at least 2 (its output concatenates the last two blocks)", "fix the config");

  const json& cd = r.At(s, "camera_decoder", "");
  c.camera.in_dim = r.Int(cd, "in_dim", "camera_decoder.");
  c.camera.embed_dim = r.Int(cd, "embed_dim", "camera_decoder.");
  c.camera.depth = r.Int(cd, "depth", "camera_decoder.");
  c.camera.num_heads = r.Int(cd, "num_heads", "camera_decoder.");
  c.camera.mlp_ratio = r.Num(cd, "mlp_ratio", "camera_decoder.");
  c.camera.ln_eps = r.Num(cd, "ln_eps", "camera_decoder.");
  c.camera.out_dim = r.Int(cd, "out_dim", "camera_decoder.");
  const json& ch = r.At(s, "camera_head", "");
  c.camera.head_dim = r.Int(ch, "dim", "camera_head.");
  c.camera.res_conv_blocks = r.Int(ch, "res_conv_blocks", "camera_head.");

  const json& pd = r.At(s, "point_decoder", "");
  c.point_decoder.in_dim = r.Int(pd, "in_dim", "point_decoder.");
  c.point_decoder.embed_dim = r.Int(pd, "embed_dim", "point_decoder.");
  c.point_decoder.depth = r.Int(pd, "depth", "point_decoder.");
  c.point_decoder.num_heads = r.Int(pd, "num_heads", "point_decoder.");
  c.point_decoder.out_dim = r.Int(pd, "out_dim", "point_decoder.");
  c.point_head_out = r.Int(r.At(s, "point_head", ""), "out", "point_head.");
  const json& ts = r.At(s, "token_splitter", "");
  c.token_splitter_dim = r.Int(ts, "dim", "token_splitter.");
  c.token_splitter_factor = 1;
  for (const auto& f : r.At(ts, "factor", "token_splitter.")) c.token_splitter_factor *= f.get<int>();

  const json& a = r.At(s, "adapter", "");
  c.adapter.hidden_in_dim = r.Int(a, "hidden_in_dim", "adapter.");
  c.adapter.context_in_dim = r.Int(a, "context_in_dim", "adapter.");
  c.adapter.embed_dim = r.Int(a, "embed_dim", "adapter.");
  c.adapter.depth = r.Int(a, "depth", "adapter.");
  c.adapter.num_heads = r.Int(a, "num_heads", "adapter.");
  c.adapter.mlp_ratio = r.Num(a, "mlp_ratio", "adapter.");
  c.adapter.ln_eps = r.Num(a, "ln_eps", "adapter.");
  c.adapter.out_dim = r.Int(a, "out_dim", "adapter.");
  c.adapter.cross_first = r.At(a, "cross_first", "adapter.").get<bool>();

  c.neck = ReadStack(r, r.At(s, "hr_neck", ""), "hr_neck");
  c.points_head = ReadStack(r, r.At(s, "hr_points_head", ""), "hr_points_head");
  c.mask_head = ReadStack(r, r.At(s, "hr_mask_head", ""), "hr_mask_head");
  if (c.points_head.dim_out.back() != 3 || c.mask_head.dim_out.back() != 1)
    Fail(path, "the points head must end in 3 channels and the mask head in 1", "fix hr_points_head/hr_mask_head.dim_out");

  const json& cl = r.At(s, "cls_decoder", "");
  c.cls_decoder.in_dim = r.Int(cl, "in_dim", "cls_decoder.");
  c.cls_decoder.context_dim = r.Int(cl, "context_dim", "cls_decoder.");
  c.cls_decoder.embed_dim = r.Int(cl, "embed_dim", "cls_decoder.");
  c.cls_decoder.depth = r.Int(cl, "depth", "cls_decoder.");
  c.cls_decoder.num_heads = r.Int(cl, "num_heads", "cls_decoder.");
  c.cls_decoder.mlp_ratio = r.Num(cl, "mlp_ratio", "cls_decoder.");
  c.cls_decoder.ln_eps = r.Num(cl, "ln_eps", "cls_decoder.");
  c.cls_decoder.out_dim = r.Int(cl, "out_dim", "cls_decoder.");
  c.scale_head_dims = r.Ints(r.At(s, "hr_scale_head", ""), "dims", "hr_scale_head.");
  if (c.scale_head_dims.size() < 2 || c.scale_head_dims.back() != 1)
    Fail(path, "hr_scale_head.dims must end in 1", "fix the config");

  const json& rope = r.At(s, "rope", "");
  c.rope_base = r.Num(rope, "base", "rope.");
  c.adapter.rope_max_len = r.Int(rope, "interpolated_max_len", "rope.");
  const json& inf = r.At(s, "inference", "");
  c.lr_max_size = r.Int(inf, "lr_max_size", "inference.");
  c.hr_token_budget_default = r.Int(inf, "hr_token_budget_default", "inference.");
  c.mask_threshold = r.Num(inf, "mask_threshold", "inference.");
  const std::pair<const char*, std::pair<int, int>> heads[] = {
      {"lr_encoder", {c.lr_encoder.embed_dim, c.lr_encoder.num_heads}}, {"hr_encoder", {c.hr_encoder.embed_dim, c.hr_encoder.num_heads}},
      {"decoder", {c.decoder.embed_dim, c.decoder.num_heads}},          {"camera_decoder", {c.camera.embed_dim, c.camera.num_heads}},
      {"point_decoder", {c.point_decoder.embed_dim, c.point_decoder.num_heads}}, {"adapter", {c.adapter.embed_dim, c.adapter.num_heads}},
      {"cls_decoder", {c.cls_decoder.embed_dim, c.cls_decoder.num_heads}}};
  for (const auto& [name, dh] : heads)
    if (dh.first < 1 || dh.second < 1 || dh.first % dh.second)
      Fail(path, std::string("config section '") + name + "' needs embed_dim divisible by a positive num_heads", "fix the config");
  if (c.patch_size < 1) Fail(path, "patch_size must be positive", "fix the config");
  // RoPE 2D needs head dims divisible by 4 (two axes, rotate-half pairs).
  for (int hd : {c.decoder.embed_dim / c.decoder.num_heads, c.camera.embed_dim / c.camera.num_heads, c.adapter.embed_dim / c.adapter.num_heads})
    if (hd % 4) Fail(path, "a RoPE head dimension (" + std::to_string(hd) + ") is not a multiple of 4", "fix embed_dim/num_heads");
  return c;
}

NetConfig LoadNetConfig(const std::string& path, const std::string& section) {
  try {
    return ReadNetConfig(path, section);
  } catch (const json::exception& e) {
    Fail(path, std::string("network config has a value of the wrong type (") + e.what() + ")", "fix the config against the schema in docs/dage.md");
  }
}

}  // namespace dage::net
