# Installation: headers, libraries and a CMake package, so that users can write
#   find_package(hlbvh CONFIG REQUIRED)
#   target_link_libraries(app PRIVATE hlbvh::hlbvh hlbvh::hlbvh_io)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

target_include_directories(hlbvh PUBLIC $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set(HLBVH_INSTALL_TARGETS hlbvh hlbvh_io)
if(TARGET hlbvh_cuda)
  list(APPEND HLBVH_INSTALL_TARGETS hlbvh_cuda)  # a static dependency of hlbvh
endif()
install(TARGETS ${HLBVH_INSTALL_TARGETS} EXPORT hlbvhTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/hlbvh DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT hlbvhTargets NAMESPACE hlbvh:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hlbvh)

set(HLBVH_CONFIG_WITH_CUDA ${HLBVH_HAVE_CUDA})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/hlbvhConfig.cmake.in
  ${PROJECT_BINARY_DIR}/hlbvhConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hlbvh)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/hlbvhConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/hlbvhConfig.cmake ${PROJECT_BINARY_DIR}/hlbvhConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hlbvh)
