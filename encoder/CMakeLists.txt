# gazecast::encoder: frame split into wall regions, YUV conversion, foveated H.264 via libx264.
add_library(gazecast_encoder
  src/layout.cpp
  src/frame.cpp
  src/h264_encoder.cpp
  src/h264_decoder.cpp
  src/wall_encoder.cpp
  src/synthetic.cpp
  src/ffmpeg_util.cpp)
add_library(gazecast::encoder ALIAS gazecast_encoder)
target_include_directories(gazecast_encoder PUBLIC include)
target_link_libraries(gazecast_encoder
  PUBLIC gazecast::common gazecast::foveation
  PRIVATE gazecast::ffmpeg gazecast::x264 Threads::Threads gazecast::warnings)
