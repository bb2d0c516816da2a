#pragma once
// Helpers the harnesses share: a private scratch folder in /dev/shm (tmp as a fallback) for
// the loaders that take a path, and loud invariant checks (abort, so libFuzzer records a crash).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>
#include <system_error>

#include <unistd.h>

namespace gazecast::fuzz {

inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    std::filesystem::path base = "/dev/shm";
    if (!std::filesystem::is_directory(base, ec)) base = std::filesystem::temp_directory_path();
    auto d = base / ("gazecast-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    // Removed at exit; a crash leaves it behind, which is what one wants to look at.
    std::atexit([] {
      std::error_code e;
      std::filesystem::remove_all(scratch_dir(), e);
    });
    return d;
  }();
  return dir;
}

inline void write_bytes(const std::filesystem::path& path, std::span<const std::uint8_t> bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

inline void write_text(const std::filesystem::path& path, std::string_view text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
}

[[noreturn]] inline void invariant_failed(const char* what, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: invariant failed: %s\n", file, line, what);
  std::abort();
}

}  // namespace gazecast::fuzz

#define GAZECAST_FUZZ_CHECK(cond) \
  do {                            \
    if (!(cond)) ::gazecast::fuzz::invariant_failed(#cond, __FILE__, __LINE__); \
  } while (0)
