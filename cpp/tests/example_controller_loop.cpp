// A minimal robot-side program: load a URDF, declare contacts and tasks, and run the WBOSC tick
// in a loop as a 1.5 kHz controller would (here against a fixed state; on a robot the state comes
// from the estimator every tick). Built against the installed package: find_package(wbosc).
#include <cmath>
#include <cstdio>
#include <string>

#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/model/robot_model.hpp"

int main() {
  using namespace wbosc;
  RobotModelOptions mo;
  mo.tracked_frames = {"lfoot", "rfoot"};
  mo.armature = Eigen::VectorXd::Constant(6, 0.0873);
  RobotModel model(std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf", mo);

  // dual support: CoM height, body yaw/pitch/roll (the paper's Sec. VI-A task set)
  WboscController controller(model, {{"lfoot"}, {"rfoot"}},
                             {{"com", TaskType::kCom, "", {2}, 0}, {"body", TaskType::kOrientation, "", {2, 1, 0}, 0}});
  Task& com = controller.task(controller.taskIndex("com"));
  com.kp << 270.0;
  com.kd << 10.0;
  Task& body = controller.task(controller.taskIndex("body"));
  body.kp << 100.0, 200.0, 210.0;
  body.kd << 0.0, 15.0, 10.0;
  controller.internal_force_reference << 20.0;  // N, pushing the feet apart

  Eigen::VectorXd q = model.neutralConfiguration(), v = Eigen::VectorXd::Zero(model.nv());
  q[2] = 0.8;
  q.tail(6) << 0.0, -0.7, 1.4, 0.0, -0.7, 1.4;
  int ok = 0;
  for (int tick = 0; tick < 1500; ++tick) {  // one second at 1.5 kHz
    com.desired_position[0] = 0.75 + 0.01 * std::sin(2.0 * M_PI * tick / 1500.0);
    if (model.update(q, v) != Status::kOk) return 1;
    if (controller.compute(model) == Status::kOk) ++ok;
  }
  std::printf("ticks ok: %d / 1500, knee torques %.2f %.2f N m, internal force %.2f N\n", ok, controller.torque()[2],
              controller.torque()[5], controller.predictedInternalForces()[0]);
  return ok == 1500 && controller.torque().allFinite() && std::abs(controller.predictedInternalForces()[0] - 20.0) < 1e-6 ? 0 : 1;
}
