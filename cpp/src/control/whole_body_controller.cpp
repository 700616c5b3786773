#include "wbosc/control/whole_body_controller.hpp"

#include <stdexcept>

namespace wbosc {

int WholeBodyController::taskIndex(const std::string& name) const {
  for (int i = 0; i < numTasks(); ++i)
    if (task(i).name() == name) return i;
  std::string known;
  for (int i = 0; i < numTasks(); ++i) known += (known.empty() ? "" : ", ") + task(i).name();
  throw std::invalid_argument("unknown task '" + name + "' (tasks: " + known + ")");
}

ControllerKind controllerNamed(const std::string& name, const char* who) {
  if (name == "wbosc") return ControllerKind::kWbosc;
  if (name == "qp") return ControllerKind::kQp;
  throw std::invalid_argument(std::string(who) + ": unknown controller '" + name + "' (known: wbosc, qp)");
}

}  // namespace wbosc

#include "wbosc/control/make_controller.hpp"

namespace wbosc {

std::unique_ptr<WholeBodyController> makeController(ControllerKind kind, const RobotModel& model,
                                                   std::vector<ContactSpec> contacts, std::vector<TaskSpec> tasks,
                                                   const WboscOptions& wbosc, QpControllerOptions qp) {
  if (kind == ControllerKind::kQp) {
    qp.dt = wbosc.dt;
    qp.torque_limit = wbosc.torque_limit;
    qp.hold_ticks = wbosc.hold_ticks;
    return std::make_unique<QpController>(model, std::move(contacts), std::move(tasks), std::move(qp));
  }
  return std::make_unique<WboscController>(model, std::move(contacts), std::move(tasks), wbosc);
}

}  // namespace wbosc
