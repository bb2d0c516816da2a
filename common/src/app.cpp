#include "gazecast/common/app.hpp"

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <regex>
#include <string>

#include "gazecast/common/log.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast {

namespace {

// CLI11's PositiveNumber / NonNegativeNumber report "Value -3 not in range 0.000000 to
// 179769313486231570814527...0.000000" (DBL_MAX in full; PositiveNumber's bound is the
// smallest double, printed as 0.000000): say what is wrong in words instead, and drop the six
// zero decimals CLI11 prints for whole-number bounds.
std::string tidy_parse_error(std::string msg) {
  static const std::regex unbounded(R"(Value (\S+) not in range (-?[0-9.]+) to [0-9]{300,}\.?[0-9]*)");
  std::smatch m;
  if (std::regex_search(msg, m, unbounded)) {
    const std::string value = m[1], bound = m[2];
    std::string what;
    if (std::strtod(bound.c_str(), nullptr) == 0.0)
      what = std::strtod(value.c_str(), nullptr) == 0.0 ? "must be greater than 0" : "must not be negative";
    else
      what = "the smallest allowed is " + bound;
    msg = m.prefix().str() + "Value " + value + " is too small (" + what + ")" + m.suffix().str();
  }
  static const std::regex zeros(R"(\b([0-9]+)\.000000\b)");
  return std::regex_replace(msg, zeros, "$1");
}

}  // namespace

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
    std::fprintf(stderr, "%s: %s\nRun with --help for usage.\n", app.get_name().c_str(), tidy_parse_error(e.what()).c_str());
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
