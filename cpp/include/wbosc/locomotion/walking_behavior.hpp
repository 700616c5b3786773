// WalkingBehavior: unsupported dynamic balancing by continuous stepping (paper Sec. V, VI-A;
// robot side). The stepping state machine of Fig. 6a,
//   dual support -> lift transition -> lifting -> landing -> landing transition -> dual support,
// alternating legs, with Table II's timings; the WBOSC task sets of Sec. VI-A (dual support:
// CoM z, yaw, pitch, roll; single support: CoM z, pitch, roll, swing foot x, y, z); the swing
// foot first rising to a lift height at fixed x, y, then a cubic to the planned landing point,
// ending when the contact switch closes (early touchdown) or descending further until it does
// (late touchdown); contact transitions through the WBOSC transition force (eqs. 1-2); the joint
// torque controllers' gain schedule switched with the stance leg; the phase-space planner run
// once when the lifting phase reaches 70 %.
#pragma once

#include <Eigen/Core>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/estimation/state_source.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/planning/phase_space_planner.hpp"
#include "wbosc/robot_io.hpp"

namespace wbosc {

struct TaskGains {
  Eigen::VectorXd kp, ki, kd;
};

struct WalkingOptions {
  std::string urdf;
  Eigen::VectorXd armature;
  std::vector<Eigen::Vector3d> led_pattern;
  double estimator_lambda = 1.0;
  bool use_truth_state = false;
  // Table II timings (s)
  double transition = 0.024, lifting = 0.145, landing = 0.15, dual_support = 0.016;
  double lift_height = 0.06;          // swing foot rise above the highest ground within reach (m)
  double touchdown_speed = 0.3;       // downward speed at the end of landing, and after it (m/s)
  double max_late = 0.1;              // s the landing may overrun before the step is forced
  double plan_fraction = 0.7;         // of the lifting phase
  double planner_rate_lead = 0.0;     // m: planner CoM velocity + ω_torso × (this · torso z axis)
  // s after touchdown during which the landed foot is not used as a rest point by the estimator
  // (the foot is still settling: impact bounce and slip); the old stance foot carries the estimate
  double estimator_settle_time = 0.0;
  // planner
  PlannerParams planner;
  double com_height = -1.0;           // desired CoM height over flat ground (< 0: the height at release)
  int surface = 0;                    // 0 flat, 1 piecewise (paper's platform surface)
  double surface_rise = 0.07, surface_x0 = 0.5, surface_x1 = 0.8, surface_x2 = 1.3, surface_x3 = 1.6;
  double goal_speed = 0.0;            // m/s: the goal moves along x at this speed (terrain walking)
  // platform terrain (surface 1): the ground is a step of surface_rise between the centres of the
  // CoM surface's blends (the platform's edges). true_ground: landing targets at that height, not
  // at the blended CoM surface minus the CoM height. edge_keepout: planned footsteps are moved to
  // at least this far (m) from an edge.
  bool true_ground = false;
  // swing references: quintic (zero acceleration at both ends of the rise and of the landing)
  // instead of the cubic rise and cubic landing (acceleration steps at the phase switches)
  bool swing_quintic = false;
  // > 0: the swing apex is max(lift_height, highest ground within reach + edge_lift) above the
  // lift-off ground, instead of lift_height above the highest ground
  double edge_lift = 0.0;
  double edge_keepout = 0.0;
  double goal_x_end = 0.0;
  // task gains (Table I): dual [com_z, yaw, pitch, roll], single [com_z, pitch, roll, foot x, y, z]
  TaskGains dual_gains, single_gains;
  Eigen::VectorXd torque_limit_stance;  // per joint (model order), applied in every phase
  double release_time = 0.3;          // the robot takes its first step after this time
  double dt = 1.0 / 1500.0;
  double foot_radius = 0.01;          // contact sphere radius: foot point height above ground
  bool first_swing_left = false;
  FaultMonitorOptions faults;         // sensor and actuator checks, and when to give up (fault_monitor.hpp)
};

enum class WalkPhase : int { kStartup = 0, kDual = 1, kLiftTransition = 2, kLifting = 3, kLanding = 4, kLandTransition = 5 };

class WalkingBehavior : public RobotSoftware {
 public:
  explicit WalkingBehavior(WalkingOptions options);
  void tick(double time, const SensorReadings& readings, RobotCommand& command) noexcept override;
  void provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept override;

  static constexpr int kTelemetry = 51;
  static const char* telemetryName(int i);
  const Eigen::Matrix<double, kTelemetry, 1>& telemetry() const { return telemetry_; }
  int steps() const { return steps_; }
  const FaultLog* faultLog() const noexcept override { return &monitor_.log(); }
  bool safeState() const { return monitor_.safe(); }

 private:
  void enter(WalkPhase phase, double time) noexcept;
  void swingReference(double time, Task& swing) noexcept;
  void planStep(double time) noexcept;
  int swingFootFrame() const { return swing_left_ ? lfoot_ : rfoot_; }
  int stanceFootFrame() const { return swing_left_ ? rfoot_ : lfoot_; }
  double groundHeight(double x, double y) const noexcept;
  double terrainHeight(double x, double y) const noexcept;  // the step itself (surface 1), else groundHeight
  std::array<double, 2> platformEdges() const noexcept;     // x of the platform's edges (surface 1)

  WalkingOptions opt_;
  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<StateSource> state_;
  std::unique_ptr<WboscController> dual_, single_left_, single_right_;  // single_left_: left foot is the stance
  std::unique_ptr<HeightSurface> surface_;
  std::unique_ptr<PrismaticInvertedPendulum> pip_;
  std::unique_ptr<PhaseSpacePlanner> planner_;
  int lfoot_ = 0, rfoot_ = 1;
  WalkPhase phase_ = WalkPhase::kStartup;
  double phase_start_ = 0.0, landing_end_ = 0.0, touchdown_time_ = -1.0;
  int landed_foot_ = -1;
  bool swing_left_ = false, planned_ = false, released_ = false, started_ = false;
  int steps_ = 0;
  Eigen::Vector3d lift_start_ = Eigen::Vector3d::Zero(), landing_start_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d landing_target_ = Eigen::Vector3d::Zero(), touchdown_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d transition_force_ = Eigen::Vector3d::Zero();
  double com_height_ = 0.8, yaw_ref_ = 0.0, lift_clearance_ = 0.0;
  PlanResult plan_;
  Eigen::VectorXd tau_;
  FaultMonitor monitor_;
  SensorReadings clean_;              // this tick's readings after the fault checks
  JointVector last_torque_;           // the previous tick's command (torque tracking check)
  Eigen::Matrix<double, kTelemetry, 1> telemetry_ = Eigen::Matrix<double, kTelemetry, 1>::Zero();
};

}  // namespace wbosc
