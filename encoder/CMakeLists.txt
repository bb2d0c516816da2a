# gazecast::encoder: frame split into wall regions, YUV conversion, foveated H.264 via libx264.
add_library(gazecast_encoder src/encoder.cpp)
add_library(gazecast::encoder ALIAS gazecast_encoder)
target_include_directories(gazecast_encoder PUBLIC include)
target_link_libraries(gazecast_encoder
  PUBLIC gazecast::common gazecast::foveation
  PRIVATE gazecast::ffmpeg gazecast::x264 gazecast::warnings)
