// Placeholder: the wall benchmark arrives with its issue.
#include <cstdio>

#include "benches.hpp"

namespace gazecast::bench {

Body add_wall(CLI::App& app) {
  auto* cmd = app.add_subcommand("wall", "wall benchmark (not implemented yet)");
  cmd->allow_extras();
  return [] {
    std::fprintf(stderr, "gazecast-bench wall: not implemented yet\n");
    return 2;
  };
}

}  // namespace gazecast::bench
