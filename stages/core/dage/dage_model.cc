#include "stages/core/dage/dage_model.h"

#include <chrono>
#include <cmath>

#include "stages/core/dage/focal_shift.h"
#include "stages/core/dage/preprocess.h"

namespace dage::net {
namespace {

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

// Keys of the checkpoint groups DAGE's inference never runs (Pi3's point decoder and head, the
// distillation token splitter): declared so a strict load accepts and ignores them.
void DeclareUnusedGroups(ParamStore& p, const NetConfig& c) {
  const auto& d = c.point_decoder;
  p.Unused("point_decoder.projects.weight", {d.embed_dim, d.in_dim});
  p.Unused("point_decoder.projects.bias", {d.embed_dim});
  for (int i = 0; i < d.depth; ++i) DeclareUnusedSelfBlock(p, "point_decoder.blocks." + std::to_string(i) + ".", d.embed_dim, c.decoder.mlp_ratio);
  p.Unused("point_decoder.linear_out.weight", {d.out_dim, d.embed_dim});
  p.Unused("point_decoder.linear_out.bias", {d.out_dim});
  const int64_t ph = int64_t(c.point_head_out) * c.patch_size * c.patch_size;
  p.Unused("point_head.proj.weight", {ph, d.out_dim});
  p.Unused("point_head.proj.bias", {ph});
  const int64_t td = c.token_splitter_dim, tf = td * c.token_splitter_factor;
  p.Unused("token_splitter.norm.weight", {td});
  p.Unused("token_splitter.norm.bias", {td});
  p.Unused("token_splitter.proj.0.weight", {tf, td});
  p.Unused("token_splitter.proj.0.bias", {tf});
  p.Unused("token_splitter.proj.2.weight", {tf, tf});
  p.Unused("token_splitter.proj.2.bias", {tf});
}

at::Tensor ToUnitFloat(const at::Tensor& u8) {  // (N, H, W, 3) uint8 -> (N, 3, H, W) float view
  return (u8.to(at::kFloat) / 255).permute({0, 3, 1, 2});
}

}  // namespace

at::Tensor SampleGrid(const at::Tensor& t, int64_t dim_h, int64_t dim_w, int64_t S) {
  auto idx = [&](int64_t L) {
    std::vector<int64_t> v;
    for (int64_t i = 0; i < L; i += S) v.push_back(i);
    if (v.back() != L - 1) v.push_back(L - 1);
    return at::tensor(v, at::TensorOptions().dtype(at::kLong));
  };
  return t.index_select(dim_h, idx(t.size(dim_h))).index_select(dim_w, idx(t.size(dim_w)));
}

at::Tensor NormalizedViewPlaneUv(int64_t width, int64_t height, double aspect) {
  const double d = std::pow(1 + std::pow(aspect, 2.0), 0.5);
  const double span_x = aspect / d, span_y = 1 / d;
  const auto opt = at::TensorOptions().dtype(at::kFloat);
  const at::Tensor u = at::linspace(-span_x * (width - 1) / width, span_x * (width - 1) / width, width, opt);
  const at::Tensor v = at::linspace(-span_y * (height - 1) / height, span_y * (height - 1) / height, height, opt);
  auto mesh = at::meshgrid({u, v}, "xy");
  return at::stack({mesh[0], mesh[1]}, -1);
}

DageModel::DageModel(const NetConfig& c, std::unique_ptr<ParamStore> params) : cfg_(c), params_(std::move(params)) {
  ParamStore& p = *params_;
  rope_.base = c.rope_base;
  encoder_ = std::make_unique<VitEncoder>(p, "encoder.", c.lr_encoder, c.patch_size, false);
  decoder_ = std::make_unique<Pi3Decoder>(p, c, &rope_);
  const auto& cam = c.camera;
  camera_decoder_ = std::make_unique<FrameDecoder>(p, "camera_decoder.", cam.in_dim, cam.embed_dim, cam.depth, cam.num_heads, cam.mlp_ratio,
                                                   cam.ln_eps, cam.out_dim, &rope_);
  camera_head_ = std::make_unique<CameraHead>(p, cam.head_dim, cam.res_conv_blocks);
  DeclareUnusedGroups(p, c);
  hr_encoder_ = std::make_unique<VitEncoder>(p, "hr_encoder.backbone.", c.hr_encoder, c.patch_size, true);
  for (size_t i = 0; i < c.hr_encoder.taps.size(); ++i)
    hr_projections_.emplace_back(p, "hr_encoder.output_projections." + std::to_string(i) + ".", c.hr_encoder.embed_dim, c.hr_encoder.dim_out, 1, false);
  hr_image_mean_ = p.Get("hr_encoder.image_mean", {1, 3, 1, 1});
  hr_image_std_ = p.Get("hr_encoder.image_std", {1, 3, 1, 1});
  points_head_ = std::make_unique<ConvStack>(p, "hr_points_head.", c.points_head);
  mask_head_ = std::make_unique<ConvStack>(p, "hr_mask_head.", c.mask_head);
  neck_ = std::make_unique<ConvStack>(p, "hr_neck.", c.neck);
  adapter_ = std::make_unique<Adapter>(p, c.adapter, c.rope_base);
  metric_ = std::make_unique<MetricScaleHead>(p, c);
  image_mean_ = p.Get("image_mean", {1, 3, 1, 1});
  image_std_ = p.Get("image_std", {1, 3, 1, 1});
  p.Finish();
}

DageOutputs DageModel::Run(const at::Tensor& lr_u8, const at::Tensor& hr_u8, int hr_num_tokens, TensorDump* dump,
                           const std::function<void(int, int)>& on_frame, StageTimes* times, const RunOptions& run) const {
  c10::InferenceMode guard;
  StageTimes local_times;
  StageTimes& tm = times ? *times : local_times;
  const int64_t N = lr_u8.size(0), P = cfg_.patch_size;
  const int64_t h = lr_u8.size(1) / P, w = lr_u8.size(2) / P;
  const int64_t Hi = hr_u8.size(1), Wi = hr_u8.size(2);
  const double aspect = double(Wi) / double(Hi);
  auto put = [&](const std::string& n, const at::Tensor& t) {
    if (dump) dump->Put(n, t);
  };

  // ---- LR stream: encoder, alternating decoder, camera --------------------------------------
  auto t0 = std::chrono::steady_clock::now();
  const at::Tensor lr_x = (ToUnitFloat(lr_u8) - image_mean_) / image_std_;
  at::Tensor tok = encoder_->PrepareTokens(lr_x);
  put("lr.pos_embed_interp", encoder_->PositionEmbedding(h, w));
  for (const auto& b : encoder_->blocks()) tok = b(tok);
  const at::Tensor lr_patches = encoder_->norm()(tok).slice(1, 1 + encoder_->num_registers());
  put("lr.encoder_patch_tokens", lr_patches);
  const int64_t R = decoder_->num_registers();
  const at::Tensor pos = DecoderPositions(N, h, w, R);
  const at::Tensor lr_hidden = (*decoder_)(lr_patches, pos);
  put("lr.decoder_concat", lr_hidden);
  put("lr.decoder_pos", pos);
  const at::Tensor cam_hidden = (*camera_decoder_)(lr_hidden, pos);
  put("cam.decoder_out", cam_hidden);
  const CameraHeadOutput cam = (*camera_head_)(cam_hidden.slice(1, R), h, w);
  put("cam.fc_rot_raw", cam.rot_raw);
  put("cam.fc_t_raw", cam.t_raw);
  put("cam.poses_c2w", cam.poses);
  tm.lr_stream += Seconds(t0);

  // ---- HR stream, fusion and dense heads, one frame at a time (memory linear in frames) ------
  int rows = 0, cols = 0;
  ModelHrGrid(hr_num_tokens, int(Wi), int(Hi), &rows, &cols);
  at::Tensor hr_x = ToUnitFloat(hr_u8);
  if (Hi != rows * P || Wi != cols * P)  // the encoder resizes only when the image is not on its grid
    hr_x = at::_upsample_bilinear2d_aa(hr_x.contiguous(), {rows * P, cols * P}, false, c10::nullopt, c10::nullopt);
  const AdapterPositions apos = MakeAdapterPositions(rows, cols, h, w, R);
  put("hr.pos_embed_interp", hr_encoder_->PositionEmbedding(rows, cols));
  put("adapter.cross_qpos", apos.cross_q);
  put("adapter.cross_kpos", apos.cross_k);
  put("adapter.self_pos", apos.self);
  std::vector<at::Tensor> uv_levels;
  for (int l = 0; l < neck_->levels(); ++l)
    uv_levels.push_back(NormalizedViewPlaneUv(int64_t(cols) << l, int64_t(rows) << l, aspect).permute({2, 0, 1}).unsqueeze(0));

  const size_t T = cfg_.hr_encoder.taps.size();
  std::vector<std::vector<at::Tensor>> tap_cls(T);
  std::vector<at::Tensor> features_all, adapter_all, cls_all, contexts, points_all, conf_all;
  for (int64_t f = 0; f < N; ++f) {
    auto t1 = std::chrono::steady_clock::now();
    const at::Tensor img = (hr_x.slice(0, f, f + 1) - hr_image_mean_) / hr_image_std_;
    at::Tensor x = hr_encoder_->PrepareTokens(img);
    std::vector<at::Tensor> maps;
    size_t next_tap = 0;
    at::Tensor cls;
    const auto& blocks = hr_encoder_->blocks();
    for (int i = 0; i < int(blocks.size()) && next_tap < T; ++i) {
      x = blocks[i](x);
      if (i != cfg_.hr_encoder.taps[next_tap]) continue;
      const at::Tensor normed = hr_encoder_->norm()(x);
      cls = normed.select(1, 0);
      tap_cls[next_tap].push_back(cls);
      const at::Tensor patches = normed.slice(1, 1 + hr_encoder_->num_registers());
      maps.push_back(hr_projections_[next_tap](patches.permute({0, 2, 1}).unflatten(2, {rows, cols}).contiguous()));
      ++next_tap;
    }
    const at::Tensor features = at::stack(maps, 1).sum(1);  // (1, C, rows, cols)
    cls_all.push_back(cls);
    const at::Tensor hr_tokens = features.flatten(2).transpose(1, 2);
    const at::Tensor adapter_out =
        run.skip_adapter ? at::zeros_like(hr_tokens) : (*adapter_)(hr_tokens, lr_hidden.slice(0, f, f + 1), apos);
    const at::Tensor fused = run.skip_adapter ? hr_tokens : hr_tokens + adapter_out;
    if (dump) features_all.push_back(features), adapter_all.push_back(adapter_out);
    tm.hr_stream += Seconds(t1);

    auto t2 = std::chrono::steady_clock::now();
    const int64_t C = fused.size(2);
    std::vector<at::Tensor> neck_in(neck_->levels());
    neck_in[0] = at::cat({fused.transpose(1, 2).reshape({1, C, rows, cols}), uv_levels[0]}, 1);
    for (int l = 1; l < neck_->levels(); ++l) neck_in[l] = uv_levels[l];
    const std::vector<at::Tensor> neck_out = (*neck_)(neck_in);
    if (dump && f == 0)
      for (size_t l = 0; l < neck_out.size(); ++l) {
        const int64_t S = int64_t(1) << l;
        put("neck.level" + std::to_string(l) + "_f0_s" + std::to_string(S), SampleGrid(neck_out[l][0], 1, 2, S));
      }
    const at::Tensor pts_raw = (*points_head_)(neck_out).back();
    const at::Tensor conf_raw = (*mask_head_)(neck_out).back();
    if (dump && f == 0) {
      put("head.points_raw_f0_s8", SampleGrid(pts_raw[0], 1, 2, 8));
      put("head.conf_raw_f0_s8", SampleGrid(conf_raw[0], 1, 2, 8));
    }
    at::Tensor pts = at::upsample_bilinear2d(pts_raw, {Hi, Wi}, false, c10::nullopt, c10::nullopt).permute({0, 2, 3, 1});
    const at::Tensor z = pts.slice(-1, 2).exp();
    points_all.push_back(at::cat({pts.slice(-1, 0, 2) * z, z}, -1));
    conf_all.push_back(at::upsample_bilinear2d(conf_raw, {Hi, Wi}, false, c10::nullopt, c10::nullopt).permute({0, 2, 3, 1}).select(-1, 0));
    contexts.push_back(metric_->ProjectContext(fused));
    tm.heads += Seconds(t2);
    if (on_frame) on_frame(int(f + 1), int(N));
  }
  if (dump) {
    for (size_t t = 0; t < T; ++t) put("hr.tap" + std::to_string(t) + "_cls_token", at::cat(tap_cls[t], 0));
    put("hr.features", at::cat(features_all, 0));
    put("hr.cls_token", at::cat(cls_all, 0));
    put("adapter.out", at::cat(adapter_all, 0));
  }
  const at::Tensor local_points = at::cat(points_all, 0);
  const at::Tensor conf = at::cat(conf_all, 0);
  put("out.local_points_s4", SampleGrid(local_points, 1, 2, 4));
  put("out.conf_logits_s4", SampleGrid(conf, 1, 2, 4));

  // ---- metric scale ----------------------------------------------------------------------
  auto t3 = std::chrono::steady_clock::now();
  const MetricScaleOutput ms = (*metric_)(at::cat(cls_all, 0), contexts);
  put("metric.cls_decoder_out", ms.cls_decoder_out);
  put("metric.pooled_cls", ms.pooled_cls);
  put("metric.log_scale", ms.log_scale);
  put("metric.scale", ms.scale);
  tm.metric += Seconds(t3);

  // ---- post-processing as DAGE.infer ------------------------------------------------------
  auto t4 = std::chrono::steady_clock::now();
  DageOutputs out;
  out.metric_scale = ms.scale.item<double>();
  out.conf_logits = conf;
  out.mask = at::sigmoid(conf) > cfg_.mask_threshold;
  out.local_points = local_points * ms.scale.view({1, 1, 1, 1});
  out.poses = cam.poses.clone();
  out.poses.slice(1, 0, 3).select(2, 3).mul_(ms.scale.view({1, 1}));
  put("infer.local_points_metric_s8", SampleGrid(out.local_points, 1, 2, 8));
  put("infer.camera_poses_metric", out.poses);
  put("infer.mask_s4", SampleGrid(out.mask.to(at::kByte), 1, 2, 4));

  // Focal/shift on the 64x64 nearest-downsampled map (points, view-plane uv and mask alike).
  const at::Tensor pts_lr = at::upsample_nearest2d(out.local_points.permute({0, 3, 1, 2}), {64, 64}, c10::nullopt, c10::nullopt)
                                .permute({0, 2, 3, 1}).contiguous();
  const at::Tensor uv = NormalizedViewPlaneUv(Wi, Hi, aspect);
  const at::Tensor uv_lr = at::upsample_nearest2d(uv.unsqueeze(0).permute({0, 3, 1, 2}), {64, 64}, c10::nullopt, c10::nullopt)
                               .squeeze(0).permute({1, 2, 0}).contiguous();
  const at::Tensor mask_lr = at::upsample_nearest2d(out.mask.to(at::kFloat).unsqueeze(1), {64, 64}, c10::nullopt, c10::nullopt).squeeze(1) > 0;
  out.focal = at::empty({N}, at::kFloat);
  out.shift = at::empty({N}, at::kFloat);
  out.intrinsics = at::zeros({N, 3, 3}, at::kFloat);
  for (int64_t f = 0; f < N; ++f) {
    const at::Tensor m = mask_lr[f];
    const at::Tensor xyz = pts_lr[f].index({m}).contiguous();  // (M, 3), row-major cells
    const at::Tensor uvm = uv_lr.index({m}).contiguous();
    put("infer.solver_xyz_f" + std::to_string(f), xyz);
    std::vector<float> xyz_v(xyz.data_ptr<float>(), xyz.data_ptr<float>() + xyz.numel());
    std::vector<float> uv_v(uvm.data_ptr<float>(), uvm.data_ptr<float>() + uvm.numel());
    const FocalShift fs = run.known_focal > 0 ? SolveShift(uv_v, xyz_v, float(run.known_focal)) : SolveFocalShift(uv_v, xyz_v);
    double fx = 0, fy = 0;
    NormalisedIntrinsics(fs.focal, aspect, &fx, &fy);
    out.focal[f] = float(fs.focal);
    out.shift[f] = float(fs.shift);
    out.intrinsics[f][0][0] = float(fx);
    out.intrinsics[f][1][1] = float(fy);
    out.intrinsics[f][0][2] = 0.5f;
    out.intrinsics[f][1][2] = 0.5f;
    out.intrinsics[f][2][2] = 1.0f;
  }
  put("infer.shift", out.shift);
  put("infer.focal", out.focal);
  put("infer.intrinsics", out.intrinsics);
  if (dump) {
    const at::Tensor homog = at::cat({out.local_points, at::ones_like(out.local_points.slice(-1, 0, 1))}, -1);
    const at::Tensor world = at::einsum("bnij,bnhwj->bnhwi", {out.poses.unsqueeze(0), homog.unsqueeze(0)}).squeeze(0).slice(-1, 0, 3);
    put("infer.global_points_s8", SampleGrid(world, 1, 2, 8));
  }
  tm.post += Seconds(t4);
  return out;
}

}  // namespace dage::net
