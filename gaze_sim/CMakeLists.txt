# gazecast::gaze_sim: gaze recordings (Tobii, EyeLink, Pupil, CSV), simulators, I-VT.
# Depends on nothing of ours.
add_library(gazecast_gaze_sim src/placeholder.cpp)
add_library(gazecast::gaze_sim ALIAS gazecast_gaze_sim)
target_include_directories(gazecast_gaze_sim PUBLIC include)
target_link_libraries(gazecast_gaze_sim PRIVATE gazecast::warnings)
