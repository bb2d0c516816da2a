# gazecast::renderer: Vulkan compute raycaster (lavapipe or any GPU), volumes, transfer functions,
# and the GLFW viewer. Shaders are compiled by glslang at build time and embedded.
include(${PROJECT_SOURCE_DIR}/cmake/GazecastShaders.cmake)

add_library(gazecast_renderer
  src/vulkan_context.cpp
  src/gpu_resources.cpp
  src/volume.cpp
  src/nifti.cpp
  src/transfer_function.cpp
  src/camera.cpp
  src/renderer.cpp
  src/viewer.cpp)
add_library(gazecast::renderer ALIAS gazecast_renderer)
target_include_directories(gazecast_renderer PUBLIC include)
target_link_libraries(gazecast_renderer
  PUBLIC gazecast::common gazecast::foveation Vulkan::Vulkan
  PRIVATE glfw ZLIB::ZLIB Threads::Threads gazecast::warnings)
gazecast_embed_shaders(gazecast_renderer SOURCES shaders/raycast.comp)

add_executable(gazecast-render app/gazecast-render.cpp)
target_link_libraries(gazecast-render PRIVATE gazecast::renderer gazecast::warnings)
