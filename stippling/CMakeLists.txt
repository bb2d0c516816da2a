# gazecast::stippling: offline weighted LBG stippling, Morton order, natural-neighbour weights.
# CGAL links privately: users of the mask never see it.
add_library(gazecast_stippling src/mask.cpp)
add_library(gazecast::stippling ALIAS gazecast_stippling)
target_include_directories(gazecast_stippling PUBLIC include)
target_link_libraries(gazecast_stippling
  PUBLIC gazecast::foveation gazecast::common
  PRIVATE CGAL::CGAL Threads::Threads gazecast::warnings)

add_executable(gazecast-stipple app/gazecast-stipple.cpp)
target_link_libraries(gazecast-stipple PRIVATE gazecast::stippling gazecast::warnings)
