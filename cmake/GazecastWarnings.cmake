# Warnings and sanitizers travel with targets through one INTERFACE library, never as
# directory-wide flags, so third-party headers are not judged by our rules.
add_library(gazecast_warnings INTERFACE)
add_library(gazecast::warnings ALIAS gazecast_warnings)
target_compile_options(gazecast_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wnon-virtual-dtor -Wcast-align -Wunused
  -Wno-missing-field-initializers
  # clang (the fuzz preset) has no -Wshadow=local; its nearest is -Wshadow-uncaptured-local.
  $<IF:$<CXX_COMPILER_ID:GNU>,-Wshadow=local,-Wshadow-uncaptured-local>
  # GCC 12 reports impossible memcpy overlaps inside std::string at -O2/-O3 (GCC bug 105329).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>
  # GCC 12 at -O3 also "sees" uninitialised members when a std::variant holding vectors is
  # moved (the ci preset's Release build); they stay visible as warnings, not errors.
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-error=uninitialized>
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-error=maybe-uninitialized>
  # Same family: out-of-bounds memcpy "seen" inside inlined std::copy (GCC bugs 105651, 106199).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-error=array-bounds>
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-error=stringop-overflow>
  $<$<BOOL:${GAZECAST_WERROR}>:-Werror>)

if(GAZECAST_SANITIZE)
  string(REPLACE ";" "," _san "${GAZECAST_SANITIZE}")
  target_compile_options(gazecast_warnings INTERFACE -fsanitize=${_san} -fno-omit-frame-pointer)
  target_link_options(gazecast_warnings INTERFACE -fsanitize=${_san})
endif()
