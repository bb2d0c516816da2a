// Placeholder: the render benchmark arrives with its issue.
#include <cstdio>

#include "benches.hpp"

namespace gazecast::bench {

Body add_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "render benchmark (not implemented yet)");
  cmd->allow_extras();
  return [] {
    std::fprintf(stderr, "gazecast-bench render: not implemented yet\n");
    return 2;
  };
}

}  // namespace gazecast::bench
