#pragma once
// What a benchmark ran on, for its report.
#include <nlohmann/json_fwd.hpp>
#include <string>

namespace gazecast {

struct MachineInfo {
  std::string cpu_model;
  int logical_cores = 0;
  double memory_gib = 0;
  std::string os;
  std::string compiler;
};

MachineInfo describe_machine();
// /proc/loadavg as one line ("unknown" where it cannot be read): timings on a shared machine
// mean little without the load they ran under.
std::string load_average();
nlohmann::json to_json(const MachineInfo& m);

}  // namespace gazecast
