file(GLOB SHAKER_DRIVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(shaker ${SHAKER_DRIVER_SOURCES})
target_link_libraries(shaker PRIVATE shaker_core CLI11::CLI11)
