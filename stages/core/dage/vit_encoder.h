// DINOv2 ViT encoder (patch embedding, class token, optional registers, position embedding
// resized to the patch grid, pre-norm blocks with LayerScale, final LayerNorm), as both streams
// use it: the LR stream returns the final-norm patch tokens; the HR stream (MoGe-2) taps blocks.
#pragma once
#include <ATen/ATen.h>

#include <string>
#include <vector>

#include "stages/core/dage/layers.h"
#include "stages/core/dage/net_config.h"

namespace dage::net {

class VitEncoder {
 public:
  VitEncoder(ParamStore& p, const std::string& prefix, const VitConfig& c, int patch_size, bool has_mask_token);

  // Position embedding (1, 1 + rows*cols, C) for a rows x cols patch grid, resized exactly as the
  // stream's DINOv2 copy does it (antialiased by output size, or by scale factor with an offset).
  at::Tensor PositionEmbedding(int64_t rows, int64_t cols) const;
  // Tokens [cls, registers, patches] of normalised images (N, 3, rows*14, cols*14).
  at::Tensor PrepareTokens(const at::Tensor& image) const;
  const std::vector<SelfBlock>& blocks() const { return blocks_; }
  const LayerNorm& norm() const { return norm_; }
  int num_registers() const { return cfg_.num_register_tokens; }

 private:
  VitConfig cfg_;
  int patch_;
  at::Tensor cls_token_, pos_embed_, register_tokens_, patch_w_, patch_b_;
  std::vector<SelfBlock> blocks_;
  LayerNorm norm_;
};

}  // namespace dage::net
