# Header-only collision-time geometry and contact laws: free functions over plain values,
# shared by the event-driven engine, the soft-sphere engine and (later) GPU code.
add_library(shaker_kernels INTERFACE)
target_include_directories(shaker_kernels INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_features(shaker_kernels INTERFACE cxx_std_20)
