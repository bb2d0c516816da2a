# gazecast::client: the powerwall side (RTP receive, reassembly, decode, MPI swap barrier) and
# the streaming server; Boost.Asio for sockets, MPI for the wall, GLFW for its windows.
add_library(gazecast_client src/client.cpp)
add_library(gazecast::client ALIAS gazecast_client)
target_include_directories(gazecast_client PUBLIC include)
target_link_libraries(gazecast_client
  PUBLIC gazecast::common gazecast::foveation gazecast::gaze_sim gazecast::encoder Boost::headers
         Threads::Threads
  PRIVATE MPI::MPI_CXX glfw gazecast::ffmpeg gazecast::warnings)
