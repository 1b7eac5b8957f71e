# Optional GPU build of the soft-sphere kernels (-DSHAKER_CUDA=ON; the top level enables the
# CUDA language). The same inline kernels as the CPU engine (core/soft/soft_kernels.hpp),
# launched one thread per sphere. shaker_core links the library and gets SHAKER_HAS_CUDA, so
# tests/test_soft_cuda.cpp runs the GPU-versus-CPU comparison instead of skipping.
# Pick the GPU with -DCMAKE_CUDA_ARCHITECTURES (90 for H100 / H200); else nvcc's default.
find_package(CUDAToolkit REQUIRED)
add_library(shaker_soft_cuda STATIC soft_cuda.cu)
target_include_directories(shaker_soft_cuda PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(shaker_soft_cuda PROPERTIES
  CUDA_STANDARD 17 CUDA_STANDARD_REQUIRED ON CUDA_EXTENSIONS OFF  # the kernels need C++17 only
  POSITION_INDEPENDENT_CODE ON
  # the top level's -Wall -Wextra -Wpedantic are host-compiler flags; nvcc takes them via -Xcompiler
  COMPILE_OPTIONS "")
target_compile_options(shaker_soft_cuda PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall,-Wextra --expt-relaxed-constexpr>)
# static runtime: the binaries need only the driver (libcuda) at run time, not libcudart
target_link_libraries(shaker_soft_cuda PUBLIC CUDA::cudart_static)
target_link_libraries(shaker_core PUBLIC shaker_soft_cuda)
target_compile_definitions(shaker_core PUBLIC SHAKER_HAS_CUDA=1)
