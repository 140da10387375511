add_library(dage_ingest ingest.cc ingest_stage.cc)
target_link_libraries(dage_ingest PUBLIC dage_scene dage_formats PRIVATE opencv_videoio spdlog::spdlog)
