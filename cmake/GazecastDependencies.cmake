# Finds every dependency of the stack. A missing one stops the configure step with the name of
# the Debian package that provides it; scripts/setup.sh installs them all.

function(gazecast_missing what debian_package)
  message(FATAL_ERROR
    "gazecast: ${what} not found. Install the Debian package '${debian_package}' "
    "(or run scripts/setup.sh, which installs everything in scripts/packages.txt).")
endfunction()

find_package(Threads REQUIRED)

# Vulkan loader + headers, and glslang to compile our compute shaders at build time.
find_package(Vulkan QUIET)
if(NOT Vulkan_FOUND)
  gazecast_missing("Vulkan (loader and headers)" "libvulkan-dev")
endif()
find_program(GAZECAST_GLSLANG NAMES glslangValidator glslang)
if(NOT GAZECAST_GLSLANG)
  gazecast_missing("glslangValidator" "glslang-tools")
endif()

find_package(glfw3 3.3 CONFIG QUIET)
if(NOT glfw3_FOUND)
  gazecast_missing("GLFW 3.3" "libglfw3-dev")
endif()

find_package(PkgConfig QUIET)
if(NOT PkgConfig_FOUND)
  gazecast_missing("pkg-config" "pkg-config")
endif()
foreach(_lib IN ITEMS libavcodec libavutil libavformat libswscale x264)
  pkg_check_modules(GAZECAST_${_lib} QUIET IMPORTED_TARGET ${_lib})
  if(NOT GAZECAST_${_lib}_FOUND)
    if(_lib STREQUAL "x264")
      gazecast_missing("${_lib}" "libx264-dev")
    else()
      string(REPLACE "lib" "" _short ${_lib})
      gazecast_missing("${_lib}" "lib${_short}-dev")
    endif()
  endif()
endforeach()
add_library(gazecast_ffmpeg INTERFACE)
add_library(gazecast::ffmpeg ALIAS gazecast_ffmpeg)
target_link_libraries(gazecast_ffmpeg INTERFACE
  PkgConfig::GAZECAST_libavcodec PkgConfig::GAZECAST_libavformat
  PkgConfig::GAZECAST_libavutil PkgConfig::GAZECAST_libswscale)
# libsodium: the back channel's message authentication (HMAC-SHA-512-256, random session keys).
pkg_check_modules(GAZECAST_libsodium QUIET IMPORTED_TARGET libsodium)
if(NOT GAZECAST_libsodium_FOUND)
  gazecast_missing("libsodium" "libsodium-dev")
endif()
add_library(gazecast_sodium INTERFACE)
add_library(gazecast::sodium ALIAS gazecast_sodium)
target_link_libraries(gazecast_sodium INTERFACE PkgConfig::GAZECAST_libsodium)

# libzstd: the remote session's lossless samples coder (delta-coded colours in Morton order).
pkg_check_modules(GAZECAST_libzstd QUIET IMPORTED_TARGET libzstd)
if(NOT GAZECAST_libzstd_FOUND)
  gazecast_missing("libzstd" "libzstd-dev")
endif()
add_library(gazecast_zstd INTERFACE)
add_library(gazecast::zstd ALIAS gazecast_zstd)
target_link_libraries(gazecast_zstd INTERFACE PkgConfig::GAZECAST_libzstd)
add_library(gazecast_x264 INTERFACE)
add_library(gazecast::x264 ALIAS gazecast_x264)
target_link_libraries(gazecast_x264 INTERFACE PkgConfig::GAZECAST_x264)

find_package(Boost 1.74 QUIET)
if(NOT Boost_FOUND)
  gazecast_missing("Boost (Asio)" "libboost-dev")
endif()

# CGAL 5 is header-only; it brings GMP/MPFR for exact predicates.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL 5 QUIET)
if(NOT CGAL_FOUND)
  gazecast_missing("CGAL 5" "libcgal-dev")
endif()

find_package(MPI QUIET COMPONENTS CXX)
if(NOT MPI_CXX_FOUND)
  gazecast_missing("MPI (C++)" "libopenmpi-dev")
endif()
find_program(GAZECAST_MPIRUN NAMES mpirun mpiexec)
if(NOT GAZECAST_MPIRUN)
  gazecast_missing("mpirun" "openmpi-bin")
endif()

find_package(nlohmann_json 3 QUIET)
if(NOT nlohmann_json_FOUND)
  gazecast_missing("nlohmann_json" "nlohmann-json3-dev")
endif()

find_package(CLI11 CONFIG QUIET)
if(NOT CLI11_FOUND)
  gazecast_missing("CLI11" "libcli11-dev")
endif()

find_package(PNG QUIET)
if(NOT PNG_FOUND)
  gazecast_missing("libpng" "libpng-dev")
endif()
find_package(ZLIB QUIET)
if(NOT ZLIB_FOUND)
  gazecast_missing("zlib" "zlib1g-dev")
endif()

if(GAZECAST_BUILD_TESTS)
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    gazecast_missing("GoogleTest" "libgtest-dev")
  endif()
endif()

# Tools that tests call (not needed to build): found here so their paths are fixed at configure.
find_program(GAZECAST_FFMPEG_CLI ffmpeg)
find_program(GAZECAST_XVFB Xvfb)
