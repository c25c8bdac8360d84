cmake_minimum_required(VERSION 3.22)
project(multimesh VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MULTIMESH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MULTIMESH_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(MULTIMESH_FUZZ "Build only the readers' libFuzzer harnesses (clang; fuzz/)" OFF)
option(MULTIMESH_TSAN "Build with ThreadSanitizer (make test-tsan)" OFF)

# One sanitizer set per tree: ASan and TSan cannot share a process, and the fuzz tree has its own.
if((MULTIMESH_SANITIZE AND MULTIMESH_TSAN) OR (MULTIMESH_FUZZ AND (MULTIMESH_SANITIZE OR MULTIMESH_TSAN)))
  message(FATAL_ERROR "MULTIMESH_SANITIZE, MULTIMESH_TSAN and MULTIMESH_FUZZ exclude each other: "
                      "build each in a tree of its own")
endif()

add_compile_options(-Wall -Wextra)
if(MULTIMESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MULTIMESH_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# What data/ (every reader, in both trees) needs.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(assimp REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc calib3d)  # imgcodecs: tests only (reference decoder)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
# PNG decoding (data/src/png_decoder.cpp): libdeflate inflates whole buffers about 3x faster than zlib.
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
find_package(PNG REQUIRED)   # data/: every PNG we write, and the layouts our decoder leaves
find_package(JPEG REQUIRED)  # data/: JPEG colour frames (libjpeg-turbo)

# The fuzz tree: the data library (every reader) and the harnesses, nothing else.
if(MULTIMESH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MULTIMESH_FUZZ needs clang (libFuzzer): CXX=clang++ cmake ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(data)
  add_subdirectory(fuzz)
  return()
endif()

# Order matters on Debian 12: Ceres before OpenVDB, or the TBB targets are defined twice.
find_package(Ceres REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(Boost 1.74 REQUIRED)  # header-only parts: Boost.Math
find_package(embree 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nanoflann REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)  # headers; render/ dlopens the library
# The stage cache's content hashes (pipeline/src/stage_cache.cpp): XXH3 reads a recording's
# images at memory speed, where a hand-written hash would be slower by an order of magnitude.
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
# ROS 1 bags without ROS (bag/): Debian's librosbag-storage-dev. Its rosbag_storage.pc cannot be
# used as it stands: it requires a pluginlib.pc that Debian's (ROS 2) pluginlib-dev does not ship,
# and its Cflags hold an escaped, unexpanded prefix. So the library is found by hand, with the
# include folders of the ROS 2 headers that rosbag/bag.h pulls in (pluginlib, class_loader,
# rcutils, rcpputils, ament_index_cpp: all dependencies of librosbag-storage-dev), and the rest
# through pkg-config as usual.
pkg_check_modules(ROSCPP_SERIALIZATION REQUIRED IMPORTED_TARGET
                  roscpp_serialization rostime cpp_common console_bridge)
find_library(ROSBAG_STORAGE_LIBRARY rosbag_storage REQUIRED)
find_path(ROSBAG_INCLUDE_DIR rosbag/bag.h REQUIRED)
set(ROSBAG_ROS2_INCLUDE_DIRS)
foreach(part pluginlib class_loader rcutils rcpputils ament_index_cpp)
  find_path(${part}_ROOT_INCLUDE_DIR ${part} PATHS /usr/include/${part} NO_DEFAULT_PATH REQUIRED)
  list(APPEND ROSBAG_ROS2_INCLUDE_DIRS ${${part}_ROOT_INCLUDE_DIR})
endforeach()
add_library(mm_rosbag INTERFACE)
# rosbag/ itself is in the default include folder, which must not be named again (-isystem
# /usr/include breaks the C++ headers' #include_next).
target_include_directories(mm_rosbag SYSTEM INTERFACE ${ROSBAG_ROS2_INCLUDE_DIRS})
target_link_libraries(mm_rosbag INTERFACE ${ROSBAG_STORAGE_LIBRARY} PkgConfig::ROSCPP_SERIALIZATION)

# A fleet over several processes (mpi/): Debian's Open MPI.
# Its C interface, from C++: the C++ bindings are deprecated and left out.
set(MPI_CXX_SKIP_MPICXX ON)
find_package(MPI REQUIRED COMPONENTS CXX)

add_subdirectory(data)
add_subdirectory(mpi)
add_subdirectory(bag)
add_subdirectory(tsdf)
add_subdirectory(meshing)
add_subdirectory(pgo)
add_subdirectory(registration)
add_subdirectory(odometry)
add_subdirectory(loops)
add_subdirectory(deform)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(grid)
add_subdirectory(synth)
add_subdirectory(pipeline)
add_subdirectory(app)
include(cmake/install.cmake)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
  add_subdirectory(fuzz)
endif()
if(MULTIMESH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
