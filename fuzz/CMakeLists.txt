# The scene-parser fuzz target (-DSHAKER_FUZZ=ON, clang only: libFuzzer, Debian's
# libfuzzer-14-dev / clang-14): the scene sources alone, with ASan and UBSan. scripts/fuzz.sh
# builds it in its own build directory and runs it for a bounded time on a corpus from scenes/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SHAKER_FUZZ=ON needs clang (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14")
endif()
file(GLOB SHAKER_SCENE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/core/scene/*.cpp)
add_executable(fuzz_scene fuzz_scene.cpp ${SHAKER_SCENE_SOURCES})
target_include_directories(fuzz_scene PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(fuzz_scene PRIVATE tomlplusplus::tomlplusplus)
target_compile_options(fuzz_scene PRIVATE -g -O1 -fno-omit-frame-pointer
                       -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address,undefined)
