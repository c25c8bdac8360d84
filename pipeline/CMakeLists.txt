# mm_pipeline: the whole multi-robot run (`multimesh run`): config, per-robot fusion and meshing,
# pose graph, robust back end, trajectory correction, deformation, merge, renders, metrics, report.
add_library(mm_pipeline
  src/config.cpp
  src/pose_graph_builder.cpp
  src/trajectory_correction.cpp
  src/robot_alignment.cpp
  src/closure_refinement.cpp
  src/closure_noise.cpp
  src/odometry_noise.cpp
  src/submap_registration.cpp
  src/evaluation.cpp
  src/triangle_bvh.cpp
  src/fusion_loop.cpp
  src/robot_stages.cpp
  src/renders.cpp
  src/stage_load.cpp
  src/stage_front_end.cpp
  src/tracking_model.cpp
  src/tracking_model_options.cpp
  src/stage_back_end.cpp
  src/stage_maps.cpp
  src/stage_merge.cpp
  src/stage_render.cpp
  src/stage_evaluation.cpp
  src/outputs.cpp
  src/stage_cache.cpp
  src/report.cpp
  src/pipeline.cpp
  src/robot_messages.cpp
  src/robot_ranks.cpp
)
target_include_directories(mm_pipeline PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include> PRIVATE src)
target_link_libraries(mm_pipeline
  PUBLIC mm_data mm_tsdf mm_pgo mm_registration mm_deform mm_odometry mm_loops Eigen3::Eigen
  PRIVATE mm_meshing mm_render embree yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json TBB::tbb
    PkgConfig::XXHASH)
# Compiled as a few unity files: its stages share the heavy headers (Eigen, JSON, spdlog) and
# their template instances, which one file per stage compiled again and again (about 40 % of its
# build time; it matters most in the sanitizer tree of CI).
set_target_properties(mm_pipeline PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 7)
