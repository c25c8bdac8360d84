# Benchmarks: each measures our code and the anchor it names side by side, on the same input, and
# prints the ratio. Run them with `make bench` (not part of `make test`).

# The load average printed before each side of a comparison, and the benchmarks' flags.
add_library(mm_bench_common STATIC machine_load.cpp value_flags.cpp)

# One block per benchmark.

# Rendering: our packet ray caster beside a one-ray-at-a-time rtcIntersect1 loop and OSMesa.
add_executable(bench_render bench_render.cpp embree_single_ray.cpp)
target_link_libraries(bench_render PRIVATE mm_render mm_synth mm_bench_common embree TBB::tbb)
# Deformation beside re-integration of the same frames at the same poses (synthetic default).
add_executable(bench_deform bench_deform.cpp)
target_link_libraries(bench_deform PRIVATE mm_pipeline mm_synth mm_bench_common TBB::tbb)

# Pose-graph optimisation: ours, a plain Ceres solve as Ceres' pose_graph_3d example and Open3D's
# global optimisation on the same graphs, one cost function; and GNC under outliers.
add_executable(bench_pgo bench_pgo.cpp ceres_pose_graph_3d.cpp)
target_link_libraries(bench_pgo PRIVATE mm_pgo mm_data mm_bench_common Ceres::ceres spdlog::spdlog)
target_compile_definitions(bench_pgo PRIVATE MM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
                                             MM_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# The back end over MPI ranks beside the single process, on the multi-robot sets with outliers
# (mpirun -n R bench_pgo_mpi).
add_executable(bench_pgo_mpi bench_pgo_mpi.cpp)
target_link_libraries(bench_pgo_mpi PRIVATE mm_pgo mm_mpi mm_data mm_bench_common spdlog::spdlog)
target_compile_definitions(bench_pgo_mpi PRIVATE MM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")

# Fusion: our TSDF + marching cubes against Open3D's ScalableTSDFVolume (scripts/bench_fusion.sh).
add_executable(bench_fusion bench_fusion.cpp)
target_link_libraries(bench_fusion PRIVATE mm_tsdf mm_meshing mm_data TBB::tbb
                                           nlohmann_json::nlohmann_json)

# Odometry: ours against Open3D 0.16's hybrid RGB-D odometry, ATE and RPE (1 s) (scripts/bench_odometry.sh).
add_executable(bench_odometry bench_odometry.cpp)
target_link_libraries(bench_odometry PRIVATE mm_odometry mm_pipeline mm_pgo mm_data
                                             nlohmann_json::nlohmann_json)

# Loop-closure detection: precision / recall against ground truth beside an ORB + PnP baseline.
find_package(OpenCV REQUIRED COMPONENTS core features2d calib3d)
add_executable(bench_loops bench_loops.cpp)
target_link_libraries(bench_loops PRIVATE mm_loops mm_synth mm_data opencv_core opencv_features2d
                      opencv_calib3d)

# ROS 1 bag import: bags of a synthetic recording, and the PNG-writing floor beside the import
# (scripts/bench_import_bag.sh).
add_executable(bag_from_dataset bag_from_dataset.cpp)
target_link_libraries(bag_from_dataset PRIVATE mm_data mm_rosbag)
