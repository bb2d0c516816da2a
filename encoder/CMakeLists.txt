# gazecast::encoder: frame split into wall regions, YUV conversion, foveated H.264 via libx264.
add_library(gazecast_encoder
  src/layout.cpp
  src/frame.cpp
  src/h264_encoder.cpp
  src/h264_decoder.cpp
  src/wall_encoder.cpp
  src/prefilter.cpp
  src/synthetic.cpp
  src/ffmpeg_util.cpp)
add_library(gazecast::encoder ALIAS gazecast_encoder)
# The prefilter's pixel loops run on every pixel of every node each frame (issue 7: 1080p at
# >= 60 fps): -O3 lets GCC vectorise them, which -O2's cheap cost model does not.
set_source_files_properties(src/prefilter.cpp PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:Release>:-O3>")
target_include_directories(gazecast_encoder PUBLIC include)
target_link_libraries(gazecast_encoder
  PUBLIC gazecast::common gazecast::foveation
  PRIVATE gazecast::ffmpeg gazecast::x264 Threads::Threads gazecast::warnings)
