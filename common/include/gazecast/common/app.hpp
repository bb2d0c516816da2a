#pragma once
// The boundary of every executable: runs the body, turns exceptions and CLI errors into one
// clear message on stderr and a non-zero exit code.
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace gazecast {

// Exit codes shared by every tool.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  // the work failed (bad input file, device error...)
inline constexpr int kExitUsage = 2;    // the command line was wrong

// Parses argv into `app`, then runs `body`. `body` returns the exit code.
int run_app(CLI::App& app, int argc, char** argv, const std::function<int()>& body);

// Adds --log-level to an app (debug|info|warn|error|off) wired to gazecast::log.
void add_log_level_option(CLI::App& app);

}  // namespace gazecast
