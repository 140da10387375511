#include "stages/core/dage/conv_stack.h"

namespace dage::net {

Conv::Conv(ParamStore& p, const std::string& prefix, int64_t in, int64_t out, int64_t k, bool replicate)
    : w(p.Get(prefix + "weight", {out, in, k, k})), b(p.Get(prefix + "bias", {out})), replicate_pad(replicate && k > 1) {}

at::Tensor Conv::operator()(const at::Tensor& x) const {
  if (!replicate_pad) return at::conv2d(x, w, b);
  const int64_t pad = w.size(2) / 2;
  return at::conv2d(at::replication_pad2d(x, {pad, pad, pad, pad}), w, b);
}

ConvStack::ConvStack(ParamStore& p, const std::string& prefix, const ConvStackConfig& c) {
  const size_t L = c.dim_res_blocks.size();
  for (size_t i = 0; i < L; ++i) {
    const std::string li = std::to_string(i);
    const int64_t d = c.dim_res_blocks[i];
    input_blocks_.push_back(c.dim_in[i] ? Conv(p, prefix + "input_blocks." + li + ".", c.dim_in[i], d, 1, false) : Conv());
    std::vector<std::pair<Conv, Conv>> blocks;
    for (int j = 0; j < c.num_res_blocks[i]; ++j) {
      const std::string pre = prefix + "res_blocks." + li + "." + std::to_string(j) + ".layers.";
      // Sequential(in_norm, act, conv, hidden_norm, act, conv): the convs are layers 2 and 5.
      Conv a(p, pre + "2.", d, d, 3, true);
      Conv b(p, pre + "5.", d, d, 3, true);
      blocks.emplace_back(std::move(a), std::move(b));
    }
    res_blocks_.push_back(std::move(blocks));
    output_blocks_.push_back(c.dim_out[i] ? Conv(p, prefix + "output_blocks." + li + ".", d, c.dim_out[i], 1, false) : Conv());
  }
  for (size_t i = 0; i + 1 < L; ++i) {
    const std::string pre = prefix + "resamplers." + std::to_string(i) + ".";
    const int64_t a = c.dim_res_blocks[i], b = c.dim_res_blocks[i + 1];
    Resampler r;
    r.type = c.resamplers[i];
    if (r.type == "conv_transpose") {
      r.up_w = p.Get(pre + "0.weight", {a, b, 2, 2});
      r.up_b = p.Get(pre + "0.bias", {b});
      r.conv = Conv(p, pre + "1.", b, b, 3, true);
    } else {
      r.conv = Conv(p, pre + "1.", a, b, 3, true);
    }
    resamplers_.push_back(std::move(r));
  }
}

std::vector<at::Tensor> ConvStack::operator()(const std::vector<at::Tensor>& inputs) const {
  std::vector<at::Tensor> out;
  at::Tensor x;
  for (size_t i = 0; i < res_blocks_.size(); ++i) {
    if (input_blocks_[i].w.defined()) {
      const at::Tensor f = input_blocks_[i](inputs[i]);
      x = x.defined() ? x + f : f;
    } else if (i < inputs.size() && inputs[i].defined()) {
      x = x.defined() ? x + inputs[i] : inputs[i];  // identity input block
    }
    for (const auto& [c1, c2] : res_blocks_[i]) x = x + c2(at::relu(c1(at::relu(x))));
    out.push_back(output_blocks_[i].w.defined() ? output_blocks_[i](x) : x);
    if (i + 1 < res_blocks_.size()) {
      const Resampler& r = resamplers_[i];
      if (r.type == "conv_transpose") {
        x = at::conv_transpose2d(x, r.up_w, r.up_b, {2, 2});
      } else if (r.type == "bilinear") {
        x = at::upsample_bilinear2d(x, {x.size(2) * 2, x.size(3) * 2}, false, 2.0, 2.0);
      } else {
        x = at::upsample_nearest2d(x, {x.size(2) * 2, x.size(3) * 2}, 2.0, 2.0);
      }
      x = r.conv(x);
    }
  }
  return out;
}

}  // namespace dage::net
