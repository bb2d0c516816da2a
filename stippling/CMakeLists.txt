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

# CGAL's own debug checks (on whenever NDEBUG is off) made the natural-neighbour stage of a
# 128x128 test mask take 15 s instead of 0.05 s in the Debug/ASan build; they check CGAL, not
# us, so they stay off in every build type. Our own checks (validate_sampling_mask) stay on.
target_compile_definitions(gazecast_stippling PRIVATE CGAL_NDEBUG)

add_executable(gazecast-stipple app/gazecast-stipple.cpp)
target_link_libraries(gazecast-stipple PRIVATE gazecast::stippling gazecast::warnings)
