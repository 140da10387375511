# The DAGE network. The torch-free parts (config, safetensors, preprocessing, focal/shift) build
# into dage_net_base so they can be fuzzed and tested without libtorch; the blocks are few files
# because every libtorch include costs seconds of compile time.
add_library(dage_net_base STATIC net_config.cc preprocess.cc focal_shift.cc)
target_link_libraries(dage_net_base PUBLIC dage_scene dage_formats ${OpenCV_LIBS} nlohmann_json::nlohmann_json)

if(DAGE_WITH_TORCH)
  add_library(dage_net STATIC params.cc layers.cc vit_encoder.cc pi3_decoder.cc camera_head.cc adapter.cc cls_decoder.cc
              conv_stack.cc dage_model.cc net_runner.cc reusing_allocator.cc gemm.cc)
  target_link_libraries(dage_net PUBLIC dage_net_base dage_base ${TORCH_LIBRARIES} ${DNNL_LIBRARY})
  target_compile_options(dage_net PRIVATE -Wno-unused-variable)
endif()
