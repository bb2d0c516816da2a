#pragma once
// One logger for every module: levelled, to stderr, with an optional prefix (an MPI rank, say)
// so lines of several processes can be told apart. FFmpeg and Vulkan messages are routed here.
#include <sstream>
#include <string>
#include <string_view>

namespace gazecast::log {

enum class Level { debug = 0, info = 1, warn = 2, error = 3, off = 4 };

void set_level(Level level);
Level level();
void set_prefix(std::string prefix);
// Parses "debug|info|warn|error|off"; returns false on anything else.
bool parse_level(std::string_view text, Level& out);

void write(Level level, std::string_view message);

template <class... Args>
std::string cat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}

template <class... Args> void debug(const Args&... a) { if (level() <= Level::debug) write(Level::debug, cat(a...)); }
template <class... Args> void info(const Args&... a) { if (level() <= Level::info) write(Level::info, cat(a...)); }
template <class... Args> void warn(const Args&... a) { if (level() <= Level::warn) write(Level::warn, cat(a...)); }
template <class... Args> void error(const Args&... a) { if (level() <= Level::error) write(Level::error, cat(a...)); }

}  // namespace gazecast::log
