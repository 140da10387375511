add_library(dage_ingest ingest.cc)
target_link_libraries(dage_ingest PUBLIC dage_scene dage_progress PRIVATE opencv_videoio)
