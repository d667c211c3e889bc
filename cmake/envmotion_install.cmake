# Install rules, the exported targets (install tree and build tree) and the package version file.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(TARGETS envmotion EXPORT envmotionTargets)
install(DIRECTORY "${PROJECT_SOURCE_DIR}/include/" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
# The single header beside the umbrella it is generated from: <prefix>/include/envmotion/envmotion_single.hpp,
# so `#include <envmotion/envmotion_single.hpp>` works with the same include path.
install(FILES "${PROJECT_SOURCE_DIR}/single_include/envmotion/envmotion.hpp"
        DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/envmotion" RENAME envmotion_single.hpp)

set(ENVMOTION_CMAKE_DIR "${CMAKE_INSTALL_DATADIR}/cmake/envmotion")
configure_package_config_file("${PROJECT_SOURCE_DIR}/cmake/envmotionConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/envmotionConfig.cmake" INSTALL_DESTINATION "${ENVMOTION_CMAKE_DIR}")
# Not ARCH_INDEPENDENT: the package may hold a compiled shared library (envmotion::c), so a
# consumer with another pointer size must not find it.
write_basic_package_version_file("${PROJECT_BINARY_DIR}/envmotionConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(EXPORT envmotionTargets NAMESPACE envmotion:: DESTINATION "${ENVMOTION_CMAKE_DIR}")
install(FILES "${PROJECT_BINARY_DIR}/envmotionConfig.cmake" "${PROJECT_BINARY_DIR}/envmotionConfigVersion.cmake"
        DESTINATION "${ENVMOTION_CMAKE_DIR}")
# Build-tree export, so find_package(envmotion) works against a build folder without installing.
export(EXPORT envmotionTargets NAMESPACE envmotion:: FILE "${PROJECT_BINARY_DIR}/envmotionTargets.cmake")
