# One GoogleTest executable per test_*.cpp; ctest discovers each test case.
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB SHAKER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${SHAKER_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE shaker_core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE SHAKER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             SHAKER_BINARY="$<TARGET_FILE:shaker>")
  add_dependencies(${name} shaker)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
