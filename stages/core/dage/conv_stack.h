// MoGe-2 ConvStack: per level an optional 1x1 input block (added to the running map), residual
// conv blocks (ReLU, 3x3, ReLU, 3x3, skip; replicate padding), an optional 1x1 output block, and a
// x2 resampler to the next level (transposed conv k2 s2 + 3x3, or bilinear/nearest x2 + 3x3).
// The neck, the points head and the mask head are three instances.
#pragma once
#include <ATen/ATen.h>

#include <string>
#include <vector>

#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_config.h"

namespace dage::net {

struct Conv {
  at::Tensor w, b;
  bool replicate_pad = false;  // 3x3 convs pad by replicating the border
  Conv() = default;
  Conv(ParamStore& p, const std::string& prefix, int64_t in, int64_t out, int64_t k, bool replicate);
  at::Tensor operator()(const at::Tensor& x) const;
};

class ConvStack {
 public:
  ConvStack(ParamStore& p, const std::string& prefix, const ConvStackConfig& c);
  // One input per level (undefined tensors where the level has no input); returns one output per
  // level (the running map, or the output block's result where there is one).
  std::vector<at::Tensor> operator()(const std::vector<at::Tensor>& inputs) const;
  int levels() const { return int(res_blocks_.size()); }

 private:
  struct Resampler {
    std::string type;
    at::Tensor up_w, up_b;  // conv_transpose
    Conv conv;
  };
  std::vector<Conv> input_blocks_, output_blocks_;     // w undefined where absent
  std::vector<std::vector<std::pair<Conv, Conv>>> res_blocks_;
  std::vector<Resampler> resamplers_;
};

}  // namespace dage::net
