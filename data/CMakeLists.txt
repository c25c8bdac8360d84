add_library(mm_data
  src/pose.cpp
  src/mesh.cpp
  src/trajectory.cpp
  src/pose_graph.cpp
  src/atomic_file.cpp
  src/heap.cpp
  src/progress.cpp
  src/image_io.cpp
  src/png_decoder.cpp
  src/libpng_codec.cpp
  src/jpeg_decoder.cpp
  src/line_reader.cpp
  src/trajectory_io.cpp
  src/dataset.cpp
  src/tum_folders.cpp
  src/loop_closure_io.cpp
  src/closure_evidence_io.cpp
  src/sequence.cpp
  src/undistortion.cpp
  src/frame_prefetcher.cpp
  src/mesh_io.cpp
  src/ply_writer.cpp
  src/ply_reader.cpp
  src/obj_writer.cpp
  src/assimp_reader.cpp
  src/g2o_io.cpp
  src/exchange.cpp
  src/scratch_folder.cpp
  src/odometry_stats_io.cpp
  src/occupancy_map_io.cpp
)
find_package(Threads REQUIRED)
target_include_directories(mm_data PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(mm_data
  PUBLIC Eigen3::Eigen
  PRIVATE Threads::Threads PkgConfig::LIBDEFLATE PNG::PNG JPEG::JPEG yaml-cpp
          assimp::assimp spdlog::spdlog nlohmann_json::nlohmann_json
          opencv_core opencv_imgproc opencv_calib3d)  # undistortion.cpp: lens distortion
