cmake_minimum_required(VERSION 3.25)
project(gazecast VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Gaze-driven foveated volume rendering and H.264 encoding")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Every executable lands in build/bin so scripts, tests and docs name one place.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(GAZECAST_WERROR "Treat compiler warnings as errors" OFF)
option(GAZECAST_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GAZECAST_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang; preset fuzz)" OFF)
set(GAZECAST_SANITIZE "" CACHE STRING "Sanitizers: empty, 'address;undefined' or 'thread'")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(GazecastWarnings)
include(GazecastDependencies)

add_subdirectory(common)
add_subdirectory(foveation)
add_subdirectory(gaze_sim)
add_subdirectory(stippling)
add_subdirectory(renderer)
add_subdirectory(encoder)
add_subdirectory(client)
add_subdirectory(bench)
if(GAZECAST_FUZZ)
  add_subdirectory(fuzz)
endif()

if(GAZECAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
