#include "stages/core/dage/camera_head.h"

namespace dage::net {

CameraHead::CameraHead(ParamStore& p, int64_t dim, int res_blocks) {
  for (int i = 0; i < res_blocks; ++i) {
    const std::string pre = "camera_head.res_conv." + std::to_string(i) + ".";
    res_.push_back({Linear(p, pre + "res_conv1.", dim, dim), Linear(p, pre + "res_conv2.", dim, dim), Linear(p, pre + "res_conv3.", dim, dim)});
  }
  mlp0_ = Linear(p, "camera_head.more_mlps.0.", dim, dim);
  mlp2_ = Linear(p, "camera_head.more_mlps.2.", dim, dim);
  fc_t_ = Linear(p, "camera_head.fc_t.", dim, 3);
  fc_rot_ = Linear(p, "camera_head.fc_rot.", dim, 9);
}

at::Tensor SvdOrthogonalize(const at::Tensor& m9) {
  const at::Tensor m = m9.reshape({-1, 3, 3});
  const at::Tensor mt = at::transpose(m / m.norm(2, {-1}, true).clamp_min(1e-12), -1, -2);
  at::Tensor u, s, v;
  std::tie(u, s, v) = at::svd(mt);
  const at::Tensor det = at::det(at::matmul(v, u.transpose(-2, -1)));
  return at::matmul(at::cat({v.slice(2, 0, 2), v.slice(2, 2) * det.view({-1, 1, 1})}, 2), u.transpose(-2, -1));
}

CameraHeadOutput CameraHead::operator()(const at::Tensor& feat_in, int64_t rows, int64_t cols) const {
  const int64_t N = feat_in.size(0);
  at::Tensor feat = feat_in;
  for (const auto& r : res_) {
    at::Tensor x = at::relu(r.l1(feat));
    x = at::relu(r.l2(x));
    x = at::relu(r.l3(x));
    feat = feat + x;
  }
  feat = at::adaptive_avg_pool2d(feat.permute({0, 2, 1}).reshape({N, -1, rows, cols}).contiguous(), {1, 1});
  feat = feat.view({N, -1});
  feat = at::relu(mlp2_(at::relu(mlp0_(feat))));
  CameraHeadOutput out;
  out.t_raw = fc_t_(feat);
  out.rot_raw = fc_rot_(feat);
  out.poses = at::zeros({N, 4, 4}, feat.options());
  out.poses.slice(1, 0, 3).slice(2, 0, 3).copy_(SvdOrthogonalize(out.rot_raw));
  out.poses.slice(1, 0, 3).select(2, 3).copy_(out.t_raw);
  out.poses.select(1, 3).select(1, 3).fill_(1.0);
  return out;
}

}  // namespace dage::net
