# gazecast::renderer: Vulkan compute raycaster (lavapipe or any GPU), volumes, transfer functions.
add_library(gazecast_renderer src/renderer.cpp)
add_library(gazecast::renderer ALIAS gazecast_renderer)
target_include_directories(gazecast_renderer PUBLIC include)
target_link_libraries(gazecast_renderer
  PUBLIC gazecast::common gazecast::foveation Vulkan::Vulkan
  PRIVATE glfw ZLIB::ZLIB gazecast::warnings)

add_executable(gazecast-render app/gazecast-render.cpp)
target_link_libraries(gazecast-render PRIVATE gazecast::renderer gazecast::warnings)
