// Placeholder: the stream benchmark arrives with its issue.
#include <cstdio>

#include "benches.hpp"

namespace gazecast::bench {

Body add_stream(CLI::App& app) {
  auto* cmd = app.add_subcommand("stream", "stream benchmark (not implemented yet)");
  cmd->allow_extras();
  return [] {
    std::fprintf(stderr, "gazecast-bench stream: not implemented yet\n");
    return 2;
  };
}

}  // namespace gazecast::bench
