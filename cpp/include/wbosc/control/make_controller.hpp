// makeController: a whole-body controller of either family for the same contacts and tasks.
#pragma once

#include <memory>
#include <vector>

#include "wbosc/control/qp_controller.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/control/whole_body_controller.hpp"

namespace wbosc {

// kWbosc: WboscController with `wbosc`; kQp: QpController with `qp`, whose dt, torque_limit and
// hold_ticks are taken from `wbosc` (one servo period and one set of limits per behaviour).
std::unique_ptr<WholeBodyController> makeController(ControllerKind kind, const RobotModel& model,
                                                   std::vector<ContactSpec> contacts, std::vector<TaskSpec> tasks,
                                                   const WboscOptions& wbosc, QpControllerOptions qp = {});

}  // namespace wbosc
