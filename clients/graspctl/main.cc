// graspctl: command line for graspd. See README.md for the verbs.
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "commands.h"
#include "grasp/text_escape.h"

namespace {

constexpr const char* kUsage =
    "usage: graspctl VERB [options]\n"
    "verbs:\n"
    "  evaluate --input FILE|- [--mu X] [--method geometric|exact|all] [--cone-edges N]\n"
    "           [--length L] [--threads N] [--no-quality]\n"
    "  plan     --local --object SPEC | [--domain ID] --object NAME   --mu X [--candidates N]\n"
    "           [--time-ms T] [--top K] [--seed S] [--method geometric|exact]\n"
    "           [--workspace FILE.json | --fingers N] [--cone-edges N] [--threads N] [--classify-all]\n"
    "           [--json]; on graspd also [--deadline-ms T] [--timeout-ms T]\n"
    "  objects | load | unload | status   (online verbs, see README.md)\n"
    "run 'graspctl VERB --help' for a verb's options\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << kUsage;
    return 2;
  }
  const std::string verb = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  try {
    if (verb == "evaluate") return graspctl::RunEvaluate(args);
    if (verb == "plan") return graspctl::RunPlan(args);
    if (verb == "objects") return graspctl::RunObjects(args);
    if (verb == "load") return graspctl::RunLoad(args);
    if (verb == "unload") return graspctl::RunUnload(args);
    if (verb == "status") return graspctl::RunStatus(args);
    if (verb == "--help" || verb == "-h" || verb == "help") {
      std::cout << kUsage;
      return 0;
    }
    std::cerr << "graspctl: unknown verb '" << grasp::EscapeControls(verb) << "'\n" << kUsage;
    return 2;
  } catch (const graspctl::UsageError& e) {
    std::cerr << "graspctl " << verb << ": " << e.message << "\n";  // usage text, may span lines
    return 2;
  } catch (const std::invalid_argument& e) {
    // Escaped: messages repeat paths, file contents and what a service sent.
    std::cerr << "graspctl " << verb << ": " << grasp::EscapeControls(e.what()) << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "graspctl " << verb << ": " << grasp::EscapeControls(e.what()) << "\n";
    return 1;
  }
}
