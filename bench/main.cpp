// gazecast-bench: offline benchmarks. Each subcommand writes JSON with its machine and config.
#include <vector>

#include "benches.hpp"
#include "gazecast/common/app.hpp"

int main(int argc, char** argv) {
  CLI::App app{"gazecast benchmarks: render speedup, stream throughput, wall latency, frame-time adaption, peers (VTK), remote session", "gazecast-bench"};
  app.require_subcommand(1);
  gazecast::add_log_level_option(app);
  std::vector<std::pair<CLI::App*, gazecast::bench::Body>> subs;
  auto before = app.get_subcommands({}).size();
  for (auto add : {gazecast::bench::add_render, gazecast::bench::add_stream, gazecast::bench::add_wall,
                    gazecast::bench::add_adapt, gazecast::bench::add_peer, gazecast::bench::add_qp_detail,
                    gazecast::bench::add_remote}) {
    auto body = add(app);
    auto all = app.get_subcommands({});
    subs.emplace_back(all.back(), body);
  }
  (void)before;
  return gazecast::run_app(app, argc, argv, [&] {
    for (auto& [cmd, body] : subs) {
      if (cmd->parsed()) return body();
    }
    return gazecast::kExitUsage;
  });
}
