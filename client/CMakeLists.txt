# gazecast::protocol: the wire protocol shared by server and wall (RTP + H.264 payload, the
# jitter/reorder buffer, back-channel messages, SDP). No sockets, no threads, no FFmpeg, so it is
# cheap to test and to fuzz.
add_library(gazecast_protocol
  src/rtp.cpp
  src/h264_rtp.cpp
  src/assembler.cpp
  src/back_channel.cpp
  src/back_channel_auth.cpp
  src/back_channel_guard.cpp
  src/fec.cpp
  src/samples_payload.cpp
  src/sdp.cpp)
add_library(gazecast::protocol ALIAS gazecast_protocol)
target_include_directories(gazecast_protocol PUBLIC include)
target_link_libraries(gazecast_protocol
  PUBLIC gazecast::common gazecast::foveation
  PRIVATE gazecast::sodium gazecast::zstd gazecast::warnings)

# gazecast::client: the powerwall side (UDP receive, decode thread, swap barrier, display) and
# the streaming server (its content from gazecast::renderer); Boost.Asio for sockets, MPI for
# the wall and the server's ranks, GLFW for the wall's windows.
# H.264 both ways comes from gazecast::encoder (its WallEncoder on the server, its H264Decoder on
# the wall), so the client links no codec library of its own.
add_library(gazecast_client
  src/scene.cpp
  src/swap_barrier.cpp
  src/mpi_barrier.cpp
  src/display.cpp
  src/server.cpp
  src/server_group.cpp
  src/strips.cpp
  src/wall_content.cpp
  src/wall_node.cpp
  src/process.cpp
  src/relay.cpp
  src/remote.cpp
  src/remote_levels.cpp
  src/remote_session.cpp)
add_library(gazecast::client ALIAS gazecast_client)
target_include_directories(gazecast_client PUBLIC include)
target_link_libraries(gazecast_client
  PUBLIC gazecast::protocol gazecast::common gazecast::foveation gazecast::gaze_sim gazecast::encoder gazecast::renderer
         gazecast::foveated
         Boost::headers Threads::Threads
  PRIVATE MPI::MPI_CXX glfw gazecast::warnings)

add_executable(gazecast-server app/gazecast-server.cpp)
target_link_libraries(gazecast-server PRIVATE gazecast::client gazecast::common gazecast::warnings)
add_executable(gazecast-wall app/gazecast-wall.cpp)
target_link_libraries(gazecast-wall PRIVATE gazecast::client gazecast::common gazecast::warnings)
add_executable(gazecast-client app/gazecast-client.cpp)
target_link_libraries(gazecast-client PRIVATE gazecast::client gazecast::common gazecast::warnings)
add_executable(gazecast-relay app/gazecast-relay.cpp)
target_link_libraries(gazecast-relay PRIVATE gazecast::client gazecast::common gazecast::warnings)
