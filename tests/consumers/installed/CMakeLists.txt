cmake_minimum_required(VERSION 3.20)
project(envmotion_consumer_installed LANGUAGES C CXX)
# CMAKE_PREFIX_PATH points at a prefix envmotion was installed to (tests/consumers/install_and_build.cmake).
find_package(envmotion 0.1 REQUIRED CONFIG)
# C++: the header-only target's include directory must come from the package (one light header,
# so the check costs a second, not a compile of the whole library).
add_executable(consumer_cxx consumer.cpp)
target_link_libraries(consumer_cxx PRIVATE envmotion::envmotion)
# C: the C ABI shared library and its header.
if(TARGET envmotion::c)
  add_executable(consumer_c consumer.c)
  target_link_libraries(consumer_c PRIVATE envmotion::c)
  set_target_properties(consumer_c PROPERTIES C_STANDARD 99)
endif()
