# mm_render: off-screen rendering of meshes. Embree ray casting (ray_caster.h), OSMesa rasterisation
# (rasterizer.h) and map-versus-sensor consistency (consistency.h). Embree, GL and OpenCV stay private.
add_library(mm_render
  src/ray_caster.cpp
  src/rasterizer.cpp
  src/consistency.cpp
  src/consistency_pass.cpp
)
target_include_directories(mm_render PUBLIC include)
target_link_libraries(mm_render
  PUBLIC mm_data Eigen3::Eigen
  PRIVATE embree TBB::tbb PkgConfig::OSMESA opencv_core opencv_imgproc)
