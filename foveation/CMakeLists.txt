# gazecast::foveation: display geometry, acuity models and the maps derived from them.
# Depends on nothing of ours (and on nothing else).
add_library(gazecast_foveation
  src/display.cpp
  src/acuity.cpp
  src/maps.cpp
  src/wall.cpp
  src/acuity_qp.cpp)
add_library(gazecast::foveation ALIAS gazecast_foveation)
target_include_directories(gazecast_foveation PUBLIC include)
target_link_libraries(gazecast_foveation PRIVATE gazecast::warnings)

add_executable(gazecast-foveation app/gazecast-foveation.cpp)
target_link_libraries(gazecast-foveation PRIVATE gazecast::foveation gazecast::common gazecast::warnings)
