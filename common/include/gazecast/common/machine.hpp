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
nlohmann::json to_json(const MachineInfo& m);

}  // namespace gazecast
