#include "gazecast/common/log.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>

namespace gazecast::log {
namespace {
std::atomic<Level> g_level{Level::info};
std::mutex g_mutex;
std::string g_prefix;  // guarded by g_mutex

const char* name(Level l) {
  switch (l) {
    case Level::debug: return "debug";
    case Level::info: return "info";
    case Level::warn: return "warn";
    case Level::error: return "error";
    case Level::off: break;
  }
  return "";
}
}  // namespace

void set_level(Level l) { g_level = l; }
Level level() { return g_level; }

void set_prefix(std::string prefix) {
  std::lock_guard lock(g_mutex);
  g_prefix = std::move(prefix);
}

bool parse_level(std::string_view text, Level& out) {
  for (Level l : {Level::debug, Level::info, Level::warn, Level::error, Level::off}) {
    if (text == (l == Level::off ? "off" : name(l))) {
      out = l;
      return true;
    }
  }
  return false;
}

void write(Level l, std::string_view message) {
  if (l < g_level.load()) return;
  std::lock_guard lock(g_mutex);
  // One fprintf per line keeps lines whole when several threads log.
  std::fprintf(stderr, "[%s%s%s] %.*s\n", g_prefix.c_str(), g_prefix.empty() ? "" : " ", name(l),
               static_cast<int>(message.size()), message.data());
}

}  // namespace gazecast::log
