#include "gazecast/common/machine.hpp"

#include <sys/utsname.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

namespace gazecast {

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string line;
  if (!in || !std::getline(in, line)) return "unknown";
  return line;
}

MachineInfo describe_machine() {
  MachineInfo m;
  std::ifstream cpu("/proc/cpuinfo");
  for (std::string line; std::getline(cpu, line);) {
    if (line.rfind("model name", 0) == 0) {
      auto colon = line.find(':');
      if (colon != std::string::npos) m.cpu_model = line.substr(colon + 2);
      break;
    }
  }
  m.logical_cores = static_cast<int>(std::thread::hardware_concurrency());
  long pages = ::sysconf(_SC_PHYS_PAGES);
  long page_size = ::sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page_size > 0) m.memory_gib = static_cast<double>(pages) * page_size / (1024.0 * 1024 * 1024);
  utsname u{};
  if (::uname(&u) == 0) m.os = std::string(u.sysname) + " " + u.release + " " + u.machine;
#if defined(__clang__)
  m.compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  m.compiler = "gcc " __VERSION__;
#endif
  return m;
}

nlohmann::json to_json(const MachineInfo& m) {
  return {{"cpu", m.cpu_model}, {"logical_cores", m.logical_cores}, {"memory_gib", m.memory_gib},
          {"os", m.os}, {"compiler", m.compiler}};
}

}  // namespace gazecast
