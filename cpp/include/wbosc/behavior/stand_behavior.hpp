// StandBehavior: the robot software of `wbosc run stand` (robot side): estimator -> model ->
// a dual-support whole-body controller (WBOSC or the QP controller) with tasks [CoM x, CoM z,
// pitch, roll] and the internal force between the feet, holding the CoM where it was when the
// robot was released.
#pragma once

#include <Eigen/Core>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/make_controller.hpp"
#include "wbosc/estimation/state_source.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/robot_io.hpp"

namespace wbosc {

struct StandOptions {
  std::string urdf;
  Eigen::VectorXd armature;
  std::string left_foot = "lfoot", right_foot = "rfoot";
  std::vector<Eigen::Vector3d> led_pattern;  // torso-frame LED positions
  // task gains [CoM x, CoM z, pitch, roll]
  Eigen::Vector4d kp = Eigen::Vector4d(100, 270, 200, 210);
  Eigen::Vector4d ki = Eigen::Vector4d(5, 20, 20, 35);
  Eigen::Vector4d kd = Eigen::Vector4d(20, 10, 15, 10);
  double com_height = -1.0;           // desired CoM height (m); < 0: the height at release
  // CoM set point: held, or moving on an ellipse in the sagittal (x, z) plane around the release
  // point: (x, z) = c + (a_x sin φ, a_z (cos φ − 1)), φ = 2π t / period (Fig. 8b)
  double ellipse_ax = 0.0, ellipse_az = 0.0, ellipse_period = 4.0, ellipse_start = 0.5;
  // contacts: surface normals (world, pointing into the robot) and friction, for the contact
  // feasibility check and the statics reference
  Eigen::Vector3d left_normal = Eigen::Vector3d::UnitZ(), right_normal = Eigen::Vector3d::UnitZ();
  double friction = 0.8;
  double internal_force = 0.0;        // F_int,ref (N), positive pushes the feet apart
  double internal_force_gain = 0.0;   // K_F
  bool internal_force_feedback = false;
  // where F_int,ref comes from: "reference" (internal_force above), "statics" (method 1),
  // "qp" (method 2, the contact-force QP; method 1 where it fails); unknown: invalid_argument
  std::string internal_force_method = "reference";
  // statics or qp: false recomputes F_int,ref every tick from that tick's task torques; true
  // computes it once, on the first tick after the release, and then commands that value as the
  // reference (the paper's use of method 1: a statics value, then tracked). Where that tick's
  // solve fails, the reference stays recomputed every tick.
  bool internal_force_at_release = false;
  // the whole-body controller: "wbosc" (WboscController) or "qp" (QpController, its options in
  // qp; dt and torque_limit are these); unknown: invalid_argument
  std::string controller = "wbosc";
  QpControllerOptions qp;
  Eigen::VectorXd torque_limit;
  double release_time = 0.0;          // before this the controller only estimates (robot supported)
  double estimator_lambda = 1.0;      // Appendix C regularisation weight (m²)
  bool use_truth_state = false;       // comparison runs only: control on the world's true state
  double dt = 1.0 / 1500.0;
  FaultMonitorOptions faults;         // sensor and actuator checks, and when to give up (fault_monitor.hpp)
};

class StandBehavior : public RobotSoftware {
 public:
  explicit StandBehavior(StandOptions options);
  void tick(double time, const SensorReadings& readings, RobotCommand& command) noexcept override;
  void provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept override;

  // telemetry of the last tick (robot-side values only)
  static constexpr int kTelemetry = 34;
  static const char* telemetryName(int i);
  const Eigen::Matrix<double, kTelemetry, 1>& telemetry() const { return telemetry_; }
  const RobotModel& model() const { return *model_; }
  const WholeBodyController& controller() const { return *controller_; }
  const StateEstimator& estimator() const { return state_->estimator(); }
  const FaultLog* faultLog() const noexcept override { return &monitor_.log(); }
  bool safeState() const { return monitor_.safe(); }

 private:
  StandOptions opt_;
  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<StateSource> state_;
  std::unique_ptr<WholeBodyController> controller_;
  Eigen::Vector3d com_des_ = Eigen::Vector3d::Zero(), com_release_ = Eigen::Vector3d::Zero();
  double release_at_ = 0.0, statics_force_ = 0.0;
  bool released_ = false, first_released_tick_ = false;
  FaultMonitor monitor_;
  SensorReadings clean_;
  JointVector last_torque_;
  std::array<Eigen::Vector3d, 2> foot_at_release_{};
  Eigen::Matrix<double, kTelemetry, 1> telemetry_ = Eigen::Matrix<double, kTelemetry, 1>::Zero();
};

}  // namespace wbosc
