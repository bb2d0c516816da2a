# gazecast::common: the support code every module may use (errors, logging, files, images,
# statistics, CLI glue). foveation and gaze_sim stay free of it on purpose.
add_library(gazecast_common
  src/log.cpp
  src/files.cpp
  src/image.cpp
  src/stats.cpp
  src/progress.cpp
  src/machine.cpp
  src/app.cpp
  src/image_quality.cpp)
add_library(gazecast::common ALIAS gazecast_common)
target_include_directories(gazecast_common PUBLIC include)
target_link_libraries(gazecast_common
  PUBLIC nlohmann_json::nlohmann_json CLI11::CLI11
  PRIVATE PNG::PNG gazecast::warnings)
