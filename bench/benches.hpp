#pragma once
// Each benchmark adds its subcommand to the app and returns the body to run when chosen.
#include <functional>

#include <CLI/CLI.hpp>

namespace gazecast::bench {

using Body = std::function<int()>;
Body add_render(CLI::App& app);
Body add_stream(CLI::App& app);
Body add_wall(CLI::App& app);
Body add_adapt(CLI::App& app);
Body add_peer(CLI::App& app);
Body add_qp_detail(CLI::App& app);
Body add_remote(CLI::App& app);

}  // namespace gazecast::bench
