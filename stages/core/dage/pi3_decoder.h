// The Pi3 stream after the LR encoder: register tokens prepended per frame, blocks alternating
// attention within a frame (even) and across all frames (odd), 2D RoPE with patches at
// (row+1, col+1) and registers at (0, 0); output = the last two blocks' outputs concatenated.
// Also the camera decoder (frame-wise transformer) and the unused point decoder's keys.
#pragma once
#include <ATen/ATen.h>

#include <vector>

#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_config.h"

namespace dage::net {

// RoPE positions (N, R + rows*cols, 2): registers (0,0), patches (row+1, col+1).
at::Tensor DecoderPositions(int64_t frames, int64_t rows, int64_t cols, int64_t registers);

class Pi3Decoder {
 public:
  Pi3Decoder(ParamStore& p, const NetConfig& c, const Rope2D* rope);
  // tokens (N, rows*cols, C) -> (N, R + rows*cols, 2C)
  at::Tensor operator()(const at::Tensor& tokens, const at::Tensor& pos) const;
  int num_registers() const { return registers_; }

 private:
  at::Tensor register_token_;
  std::vector<SelfBlock> blocks_;
  int registers_;
};

// TransformerDecoder: projects -> frame-wise RoPE blocks (no LayerScale, no qk-norm) -> linear_out.
class FrameDecoder {
 public:
  FrameDecoder(ParamStore& p, const std::string& prefix, int64_t in_dim, int64_t dim, int depth, int64_t heads, double mlp_ratio,
               double ln_eps, int64_t out_dim, const Rope2D* rope);
  at::Tensor operator()(const at::Tensor& x, const at::Tensor& pos) const;

 private:
  Linear projects_, linear_out_;
  std::vector<SelfBlock> blocks_;
};

}  // namespace dage::net
