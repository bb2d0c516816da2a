#include "gazecast/common/app.hpp"

#include <cstdio>
#include <exception>

#include "gazecast/common/log.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast {

int run_app(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: %s\nRun with --help for usage.\n", app.get_name().c_str(), e.what());
    return kExitUsage;
  }
  try {
    return body();
  } catch (const ErrorException& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", app.get_name().c_str(), e.what());
  }
  return kExitFailure;
}

void add_log_level_option(CLI::App& app) {
  app.add_option_function<std::string>(
         "--log-level",
         [](const std::string& text) {
           log::Level l{};
           if (!log::parse_level(text, l)) throw CLI::ValidationError("--log-level", "expected debug|info|warn|error|off");
           log::set_level(l);
         },
         "Logging threshold: debug, info, warn, error or off")
      ->default_str("info");
}

}  // namespace gazecast
