#pragma once
// graspctl's verbs. Each takes the arguments after the verb and returns the
// process exit code: 0 success, 1 a failure of the operation (timeout, service
// error), 2 bad usage or bad input (the message on stderr names what is wrong).

#include <span>
#include <string>

namespace graspctl {

using Args = std::span<const std::string>;

int RunEvaluate(Args args);   // evaluate_command.cc
int RunPlan(Args args);       // plan_command.cc (--local in-process, else over DDS)
int RunPlanOnline(Args args); // dds_commands.cc: plan without --local (args without --local)
int RunObjects(Args args);    // online verbs, dds_commands.cc
int RunLoad(Args args);
int RunUnload(Args args);
int RunStatus(Args args);

/// Thrown by verbs for bad usage; main prints it and exits 2.
struct UsageError {
  std::string message;
};

}  // namespace graspctl
