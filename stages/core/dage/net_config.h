// Sizes and flags of a DAGE network, read from a JSON config in the "dage-golden-config/1"
// schema (docs/dage.md): named sections (for example `tiny` and `full`), each a complete set of
// sizes. Every block of the network takes its dimensions from here, never from constants.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace dage::net {

struct VitConfig {            // a DINOv2 ViT encoder
  int embed_dim = 1024, depth = 24, num_heads = 16;
  double mlp_ratio = 4, ln_eps = 1e-6;
  int num_register_tokens = 0;
  int pos_embed_grid = 37;
  bool pos_antialias = false; // LR stream: antialiased bicubic by output size
  double pos_offset = 0.0;    // HR stream: bicubic by scale factor (rows + offset) / grid
  std::vector<int> taps;      // HR stream: 0-based blocks whose normed output is tapped
  int dim_out = 0;            // HR stream: 1x1 projection width of the taps
};

struct DecoderConfig {        // Pi3 alternating frame/global decoder
  int depth = 36, embed_dim = 1024, num_heads = 16;
  double mlp_ratio = 4, ln_eps = 1e-6, qk_norm_eps = 1e-5;
  int num_register_tokens = 5;
};

struct CameraConfig {         // camera decoder + head
  int in_dim = 2048, embed_dim = 1024, depth = 5, num_heads = 16, out_dim = 512;
  double mlp_ratio = 4, ln_eps = 1e-6;
  int head_dim = 512, res_conv_blocks = 2;
};

struct UnusedDecoderConfig {  // point_decoder: in the checkpoint, unused at inference
  int in_dim = 2048, embed_dim = 1024, depth = 5, num_heads = 16, out_dim = 1024;
};

struct AdapterConfig {
  int hidden_in_dim = 1024, context_in_dim = 2048, embed_dim = 1024, depth = 3, num_heads = 16, out_dim = 1024;
  double mlp_ratio = 4, ln_eps = 1e-6;
  bool cross_first = true;
  int rope_max_len = 32;      // interpolated RoPE of the self-attention
};

struct ConvStackConfig {      // MoGe-2 ConvStack
  std::vector<int> dim_in;            // 0 = no input block at that level
  std::vector<int> dim_res_blocks;
  std::vector<int> num_res_blocks;
  std::vector<int> dim_out;           // 0 = no output block
  std::vector<std::string> resamplers;
};

struct ClsDecoderConfig {
  int in_dim = 1024, context_dim = 1024, embed_dim = 1024, depth = 3, num_heads = 16, out_dim = 1024;
  double mlp_ratio = 4, ln_eps = 1e-6, qk_norm_eps = 1e-5;
};

struct NetConfig {
  int patch_size = 14;
  std::array<float, 3> image_mean{0.485f, 0.456f, 0.406f}, image_std{0.229f, 0.224f, 0.225f};
  VitConfig lr_encoder, hr_encoder;
  DecoderConfig decoder;
  CameraConfig camera;
  UnusedDecoderConfig point_decoder;
  int point_head_out = 3;
  int token_splitter_dim = 1024, token_splitter_factor = 4;  // factor = product of the (2, 2) split
  AdapterConfig adapter;
  ConvStackConfig neck, points_head, mask_head;
  ClsDecoderConfig cls_decoder;
  std::vector<int> scale_head_dims;
  double rope_base = 100.0;
  // inference
  int lr_max_size = 252;
  int hr_token_budget_default = 3600;
  double mask_threshold = 0.2;
  std::string section;
};

// Reads `section` ("tiny", "full", ...) of the config file; throws dage::Error naming the file and
// the missing or inconsistent field.
NetConfig LoadNetConfig(const std::string& path, const std::string& section);

}  // namespace dage::net
