# `cmake --install`: the multimesh executable, every stage library with its public headers, and a
# CMake package, so that another project can write
#
#   find_package(multimesh REQUIRED)
#   target_link_libraries(app PRIVATE multimesh::pipeline)
#
# Each library mm_<stage> is exported as multimesh::<stage>. The libraries are shared, and the
# installed ones find each other through a relative RPATH, so an install prefix can be moved.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(MM_INSTALLED_STAGES data tsdf meshing pgo registration odometry loops deform render synth
                        pipeline bag grid report mpi)
set(MM_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/multimesh)

foreach(stage ${MM_INSTALLED_STAGES})
  if(TARGET mm_${stage})  # stages a tree does not build (the fuzz tree) are left out
    set_target_properties(mm_${stage} PROPERTIES EXPORT_NAME ${stage}
                          INSTALL_RPATH "$ORIGIN")
    install(TARGETS mm_${stage} EXPORT multimeshTargets
            LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
            ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/${stage}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  endif()
endforeach()

set_target_properties(multimesh PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS multimesh EXPORT multimeshTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(EXPORT multimeshTargets NAMESPACE multimesh:: DESTINATION ${MM_PACKAGE_DIR})
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/multimeshConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/multimeshConfig.cmake
                              INSTALL_DESTINATION ${MM_PACKAGE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/multimeshConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/multimeshConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/multimeshConfigVersion.cmake
        DESTINATION ${MM_PACKAGE_DIR})
