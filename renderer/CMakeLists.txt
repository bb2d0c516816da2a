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
  src/camera_path.cpp
  src/cost_model.cpp
  src/krls.cpp
  src/adapt.cpp
  src/realtime.cpp
  src/renderer.cpp
  src/viewer.cpp
  src/window_swapchain.cpp)
add_library(gazecast::renderer ALIAS gazecast_renderer)
target_include_directories(gazecast_renderer PUBLIC include)
target_link_libraries(gazecast_renderer
  PUBLIC gazecast::common gazecast::foveation Vulkan::Vulkan
  PRIVATE glfw ZLIB::ZLIB Threads::Threads gazecast::warnings)
gazecast_embed_shaders(gazecast_renderer SOURCES shaders/raycast.comp)

add_executable(gazecast-render app/gazecast-render.cpp)
target_link_libraries(gazecast-render PRIVATE gazecast::renderer gazecast::warnings)

# gazecast::foveated: the foveated frame on top of the raycaster (issue 8): mask buffers,
# compaction, reconstruction, temporal smoothing; masks built with the stippler and cached.
add_library(gazecast_foveated
  src/foveated.cpp
  src/foveated_mask.cpp
  src/foveated_quality.cpp
  src/foveated_session.cpp
  src/adaptive.cpp)
add_library(gazecast::foveated ALIAS gazecast_foveated)
target_include_directories(gazecast_foveated PUBLIC include)
target_link_libraries(gazecast_foveated
  PUBLIC gazecast::renderer gazecast::stippling gazecast::gaze_sim gazecast::common
  PRIVATE glfw gazecast::warnings)
gazecast_embed_shaders(gazecast_foveated SOURCES
  shaders/compact_count.comp shaders/compact.comp shaders/coarse.comp shaders/reconstruct.comp
  shaders/temporal.comp shaders/upsample.comp)

add_executable(gazecast-view app/gazecast-view.cpp)
target_link_libraries(gazecast-view PRIVATE gazecast::foveated gazecast::gaze_sim gazecast::warnings)
