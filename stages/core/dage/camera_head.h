// Pi3 camera head: residual MLP blocks over the camera decoder's patch tokens, mean pooling, MLP,
// translation (3) and 9D rotation, projected to SO(3) by SVD; camera-to-world 4x4, fp32.
#pragma once
#include <ATen/ATen.h>

#include <vector>

#include "stages/core/dage/layers.h"

namespace dage::net {

struct CameraHeadOutput {
  at::Tensor rot_raw, t_raw, poses;  // (N, 9), (N, 3), (N, 4, 4)
};

class CameraHead {
 public:
  CameraHead(ParamStore& p, int64_t dim, int res_blocks);
  // feat (N, rows*cols, dim), registers already dropped.
  CameraHeadOutput operator()(const at::Tensor& feat, int64_t rows, int64_t cols) const;

 private:
  struct ResBlock {
    Linear l1, l2, l3;
  };
  std::vector<ResBlock> res_;
  Linear mlp0_, mlp2_, fc_t_, fc_rot_;
};

// Nearest rotation of each row-normalised 3x3 (as Pi3's svd_orthogonalize): (N, 9) -> (N, 3, 3).
at::Tensor SvdOrthogonalize(const at::Tensor& m9);

}  // namespace dage::net
