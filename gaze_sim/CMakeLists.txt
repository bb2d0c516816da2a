# gazecast::gaze_sim: gaze recordings (Tobii, EyeLink, Pupil, CSV), simulators, I-VT.
# Depends on nothing of ours (and on nothing but the standard library).
add_library(gazecast_gaze_sim
  src/random.cpp
  src/read.cpp
  src/read_tobii.cpp
  src/read_eyelink.cpp
  src/read_pupil.cpp
  src/summary.cpp
  src/ivt.cpp
  src/simulate.cpp
  src/wall_users.cpp
  src/source.cpp)
add_library(gazecast::gaze_sim ALIAS gazecast_gaze_sim)
target_include_directories(gazecast_gaze_sim PUBLIC include)
target_link_libraries(gazecast_gaze_sim PRIVATE gazecast::warnings)

add_executable(gazecast-gaze app/gazecast-gaze.cpp)
target_link_libraries(gazecast-gaze PRIVATE gazecast::gaze_sim gazecast::common gazecast::warnings)
