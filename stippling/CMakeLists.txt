# gazecast::stippling: offline weighted LBG stippling, Morton order, natural-neighbour weights.
# CGAL links privately: users of the mask never see it. Only lbg.cpp and weights.cpp include
# CGAL headers (they compile slowly); the mask format and loader have no CGAL at all.
add_library(gazecast_stippling
  src/mask.cpp
  src/stipple.cpp
  src/preview.cpp
  src/lbg.cpp
  src/weights.cpp)
add_library(gazecast::stippling ALIAS gazecast_stippling)
target_include_directories(gazecast_stippling PUBLIC include)
target_link_libraries(gazecast_stippling
  PUBLIC gazecast::foveation gazecast::common
  PRIVATE CGAL::CGAL ZLIB::ZLIB Threads::Threads gazecast::warnings)

add_executable(gazecast-stipple app/gazecast-stipple.cpp)
target_link_libraries(gazecast-stipple PRIVATE gazecast::stippling gazecast::warnings)
