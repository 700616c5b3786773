// WalkingBehavior: unsupported dynamic balancing by continuous stepping (paper Sec. V, VI-A;
// robot side). The stepping state machine of Fig. 6a,
//   dual support -> lift transition -> lifting -> landing -> landing transition -> dual support,
// with Table II's timings; the WBOSC task sets of Sec. VI-A (dual support: CoM z, yaw, pitch,
// roll; single support: CoM z, pitch, roll, swing foot x, y, z); contact transitions through the
// WBOSC transition force (eqs. 1-2); the swing foot's reference (swing_trajectory.hpp): a rise to
// a lift height at fixed x, y, then a polynomial to the landing point, ending when the contact
// switch closes (early touchdown) or descending further until it does (late touchdown); the joint
// torque controllers' gain schedule switched with the stance leg; the fault monitor's safe state.
// Which foot steps, where it lands and when are the step strategy's (step_strategy.hpp; the
// default PhaseSpaceStepper, phase_space_stepper.hpp). The ground is what a perception system
// gives: a height map (terrain/height_map.hpp), from which come the landing heights, the edges
// footsteps keep off, the swing's clearance and the CoM height surface.
#pragma once

#include <Eigen/Core>

#include <array>
#include <functional>
#include <memory>

#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/make_controller.hpp"
#include "wbosc/estimation/state_source.hpp"
#include "wbosc/locomotion/step_strategy.hpp"
#include "wbosc/locomotion/swing_trajectory.hpp"
#include "wbosc/locomotion/walking_options.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/robot_io.hpp"
#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

// The behaviour's telemetry vector, by name: the first element of each channel (3-vectors x, y,
// z; quaternions x, y, z, w). WalkingBehavior::telemetryName gives each element's name (the log's
// robot_* channels); the two are checked against each other at compile time.
using StepStrategyFactory = std::function<std::unique_ptr<StepStrategy>(const WalkingOptions&, const Terrain&)>;
// The built-in strategies by name ("phase_space"); throws std::invalid_argument naming an unknown one.
std::unique_ptr<StepStrategy> makeStepStrategy(const WalkingOptions& options, const Terrain& terrain);

// The contact transitions' weight w of the foot that lifts (1 -> 0, linear over the lift
// transition) or lands (0 -> 1 over the landing transition), t s into a phase of `transition` s;
// 0 in every other phase. WBOSC's transition-force ramp is f_trans = w f_dual->single (eq. 1).
double transitionWeight(WalkPhase phase, double t, double transition) noexcept;
// Contact switching by force bounds: that foot's normal-force bound (N), w times its dual-support
// load, the normal part of eq. 2's f_dual->single (F_r, the force on the ground, world z up; a
// pull counts as no load).
double transitionNormalForceBound(double w, const Eigen::Vector3d& transition_force) noexcept;

namespace walk_telemetry {
enum Channel : int {
  kPhase = 0, kSwingLeft = 1, kSteps = 2, kEstCom = 3, kEstComVelocity = 6, kPlanFoot = 9, kPlanSwitchX = 11,
  kPlanSwitchDx = 12, kPlanSwitchY = 13, kPlanSwitchDy = 14, kPlanTime = 15, kPlanIterations = 16, kPlanClamped = 17,
  kPlanExtension = 18, kSwingTarget = 19, kSwingDesired = 22, kEstQuaternion = 25, kStatus = 29,
  kTransitionWeight = 30, kComHeightDesired = 31, kGoalX = 32, kTouchdownTime = 33, kReleased = 34,
  kEstimatorStatus = 35, kSwingFoot = 36, kRankDeficit = 39, kGyroOnlyQuaternion = 40, kMocapOnlyQuaternion = 44,
  kFaultFlags = 48, kSafeState = 49, kPlanTimingShift = 50, kPositionInnovation = 51, kVelocityInnovation = 52,
  kSwingXyFraction = 53, kStepAborts = 54, kCount = 55
};
}  // namespace walk_telemetry

class WalkingBehavior : public RobotSoftware {
 public:
  // The stepping decisions come from the strategy `factory` makes (given the options and the
  // perceived terrain, which outlives it); without one, from makeStepStrategy (options.step_strategy).
  explicit WalkingBehavior(WalkingOptions options, const StepStrategyFactory& factory = nullptr);
  void tick(double time, const SensorReadings& readings, RobotCommand& command) noexcept override;
  void provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept override;

  static constexpr int kTelemetry = walk_telemetry::kCount;
  static const char* telemetryName(int i);
  const Eigen::Matrix<double, kTelemetry, 1>& telemetry() const { return telemetry_; }
  int steps() const { return steps_; }
  const FaultLog* faultLog() const noexcept override { return &monitor_.log(); }
  bool safeState() const { return monitor_.safe(); }

 const StepStrategy& strategy() const { return *strategy_; }

 private:
  void enter(WalkPhase phase, double time) noexcept;
  // the swing reference now (the phase's segment), into the swing task
  void swingReference(double time, Task& swing) noexcept;
  // the same, returned as a value (the state a new landing segment starts from)
  SwingPoint referenceNow(double time) noexcept;
  // what the strategy sees now, for an event
  StepContext context(StepEvent event, double time) const noexcept;
  // a landing segment from the swing reference's state now to `target`, ending landing_end s
  // after the landing phase began, shaped to clear the perceived ground (path_clearance)
  void landFrom(const SwingPoint& from, double segment_start, double landing_end, const Eigen::Vector3d& target) noexcept;
  Task& swingTask() noexcept { return (swing_left_ ? *single_right_ : *single_left_).task(2); }
  int swingFootFrame() const { return swing_left_ ? lfoot_ : rfoot_; }
  int stanceFootFrame() const { return swing_left_ ? rfoot_ : lfoot_; }
  void writeTelemetry(const WholeBodyController& c, Status status, double weight, double z_des) noexcept;

  WalkingOptions opt_;
  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<StateSource> state_;
  std::unique_ptr<WholeBodyController> dual_, single_left_, single_right_;  // single_left_: left foot is the stance
  std::unique_ptr<Terrain> terrain_;   // the perceived ground; its comSurface() is the CoM surface
  std::unique_ptr<StepStrategy> strategy_;
  SwingTrajectory swing_;
  int lfoot_ = 0, rfoot_ = 1;
  WalkPhase phase_ = WalkPhase::kStartup;
  double phase_start_ = 0.0, touchdown_time_ = -1.0;
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();  // the landing target the strategy last named
  int landed_foot_ = -1;
  bool swing_left_ = false, released_ = false, started_ = false;
  int steps_ = 0;
  Eigen::Vector3d touchdown_point_ = Eigen::Vector3d::Zero(), transition_force_ = Eigen::Vector3d::Zero();
  double com_height_ = 0.8, yaw_ref_ = 0.0;
  Eigen::VectorXd tau_;
  FaultMonitor monitor_;
  SensorReadings clean_;              // this tick's readings after the fault checks
  JointVector last_torque_;           // the previous tick's command (torque tracking check)
  Eigen::Matrix<double, kTelemetry, 1> telemetry_ = Eigen::Matrix<double, kTelemetry, 1>::Zero();
};

}  // namespace wbosc
