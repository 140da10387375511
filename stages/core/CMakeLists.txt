add_subdirectory(classical)
add_library(dage_core_dage dage_core.cc dage_net_command.cc)
target_link_libraries(dage_core_dage PUBLIC dage_scene PRIVATE CLI11::CLI11)
