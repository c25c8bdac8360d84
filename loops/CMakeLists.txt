# mm_loops: loop-closure detection across robots (keyframes, place recognition, verification).
find_package(OpenCV REQUIRED COMPONENTS core imgproc features2d)
add_library(mm_loops
  src/keyframes.cpp
  src/orb_features.cpp
  src/vocabulary.cpp
  src/verification.cpp
  src/detect.cpp
  src/keyframe_messages.cpp
  src/options.cpp
)
target_include_directories(mm_loops PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(mm_loops
  PUBLIC mm_data mm_registration Eigen3::Eigen
  PRIVATE opencv_core opencv_imgproc opencv_features2d TBB::tbb)
