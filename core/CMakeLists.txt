# Every .cpp under core/ belongs to the engine library; one concern per file.
file(GLOB_RECURSE SHAKER_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(shaker_core STATIC ${SHAKER_CORE_SOURCES})
target_include_directories(shaker_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shaker_core PUBLIC shaker_kernels OpenMP::OpenMP_CXX Eigen3::Eigen
                      tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json PkgConfig::FFTW3 ${HDF5_C_LIBRARIES})
target_include_directories(shaker_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
find_library(VORO_LIB voro++ REQUIRED)
find_path(VORO_INCLUDE voro++.hh PATH_SUFFIXES voro++ REQUIRED)
target_include_directories(shaker_core SYSTEM PUBLIC ${VORO_INCLUDE})
target_link_libraries(shaker_core PUBLIC ${VORO_LIB})
target_compile_definitions(shaker_core PRIVATE SHAKER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(SHAKER_HAVE_MPI)
  # Only core/run/ranks.cpp includes <mpi.h>; everything else sees ranks.hpp.
  target_link_libraries(shaker_core PUBLIC MPI::MPI_C)
  target_compile_definitions(shaker_core PRIVATE SHAKER_HAVE_MPI=1)
endif()

# The event-driven engines are built without straight-line (SLP) vectorisation. GCC 12 packs
# pairs of a record's fields (x and y, vx and vy, the plan's times) into 16-byte vector loads
# and stores; on the chain of dependent steps of each event that costs more than it saves,
# plausibly through store-to-load forwarding between 8- and 16-byte accesses. Without it:
# 0.972x and 0.981x the time at L = 100, A3 (alternating whole-process runs), 0.977x at A1;
# the output is bit-identical (docs/benchmarks.md).
set(SHAKER_EVENT_DRIVEN_SOURCES ${SHAKER_CORE_SOURCES})
list(FILTER SHAKER_EVENT_DRIVEN_SOURCES INCLUDE REGEX "/core/p?edmd/[^/]*\\.cpp$")
set_source_files_properties(${SHAKER_EVENT_DRIVEN_SOURCES} PROPERTIES COMPILE_OPTIONS
                            -fno-tree-slp-vectorize)
