// WalkingBehavior: unsupported dynamic balancing by continuous stepping (paper Sec. V, VI-A;
// robot side). The stepping state machine of Fig. 6a,
//   dual support -> lift transition -> lifting -> landing -> landing transition -> dual support,
// alternating legs, with Table II's timings; the WBOSC task sets of Sec. VI-A (dual support:
// CoM z, yaw, pitch, roll; single support: CoM z, pitch, roll, swing foot x, y, z); the swing
// foot first rising to a lift height at fixed x, y, then a cubic to the planned landing point (a
// wide step: from its plan on, SwingOptions::early_landing_travel),
// ending when the contact switch closes (early touchdown) or descending further until it does
// (late touchdown); contact transitions through the WBOSC transition force (eqs. 1-2); the joint
// torque controllers' gain schedule switched with the stance leg; the phase-space planner run
// once when the lifting phase reaches 70 %. The ground is what a perception system gives: a
// height map (terrain/height_map.hpp), from which come the landing heights, the edges footsteps
// keep off, the swing's clearance and the CoM height surface; no option names a terrain.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/estimation/state_source.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/planning/phase_space_planner.hpp"
#include "wbosc/robot_io.hpp"
#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

struct TaskGains {
  Eigen::VectorXd kp, ki, kd;
};

// Table II's timings, and when the robot is released and plans (s unless said)
struct WalkingTiming {
  double transition = 0.024, lifting = 0.145, landing = 0.15, dual_support = 0.016;
  double max_late = 0.1;              // the landing may overrun this long before the step is forced
  double plan_fraction = 0.7;         // of the lifting phase: when the planner runs
  // (not in the paper, which plans once) a re-plan in the landing phase when the CoM velocity
  // leaves the plan's own prediction by more than replan_velocity_error (m/s; a push after the
  // plan): the step under way answers it. Checked every replan_period s, until replan_until s
  // before the nominal switch; the landing polynomial restarts from the reference's position,
  // velocity and acceleration. 0: plan once. Undisturbed steps are planned exactly as without it.
  // Never while the fault monitor flags a sensor the velocity estimate rests on (a frozen encoder,
  // a rejected gyro sample): that velocity is not worth re-planning from.
  double replan_velocity_error = 0.0;
  double replan_period = 0.01;
  double replan_until = 0.06;         // (config/hume.toml: 0, with replan_consistency 0.04)
  // m/s: no re-plan while the leg odometry's base velocity and the motion capture's disagree by
  // more than this (StateEstimator::velocityInnovation(), horizontal): the velocity that left the
  // prediction is then the odometry's error (a frozen encoder before it is flagged), not a push.
  // 0 (or below): no check; nor with estimator.use_truth_state. Between motion-capture frames
  // (and through a dropout or an outage) the check uses the last frame's value.
  double replan_consistency = 0.0;
  // m (not in the paper): at the end of the landing transition, when the lateral capture point
  // y + ẏ/ω (ω = √(g/h), h the CoM's height above the foot) lies outside the foot that has just
  // landed by more than this, the same foot steps again instead of the other (which could only
  // land beside it: no crossing). Undisturbed realistic stepping keeps it 1.9 cm or more inside
  // (docs/experiments.md). < 0: off, the feet alternate (the paper).
  double restep_margin = -1.0;
  // m/s: no re-step while the leg odometry's and the motion capture's base velocities differ by
  // more than this (a touchdown's bounce corrupting the odometry the decision rests on); as
  // replan_consistency. 0 (or below): no check; nor with estimator.use_truth_state.
  double restep_consistency = 0.0;
  // m (not in the paper): a push that carries the lateral capture point outward past the stance
  // foot by more than this early in a step, when the swinging foot could only land beside the
  // stance foot (no crossing), may abort the step: during the lift transition the other foot lifts
  // instead; in the lifting, the foot is put back down at its lift-off point over abort_landing s
  // (no re-plan), and the stance foot steps next. At most once per step. Only where the
  // linear pendulum says the stance foot's own step then meets the smaller outward CoM velocity
  // than after landing beside it (a wide stance: the aborted way pivots far from the CoM). As the
  // re-step, not while the odometry and the motion capture disagree (restep_consistency). < 0: off.
  double abort_margin = -1.0;
  double abort_landing = 0.06;
  double release_time = 0.3;          // the robot takes its first step after this time
};

// the swing foot's path: a rise at fixed x, y to an apex, then a polynomial to the landing point
struct SwingOptions {
  double lift_height = 0.06;          // m: apex above the lift-off ground, at least
  double clearance = 0.02;            // m: and at least this above the highest ground within reach
  // m: "within reach": ±reach along x, ±0.05 m along y of lift-off. About the swing's own travel:
  // with 0.35 m (a whole step each way) the robot lifted 9 cm well before the platform and 12 cm
  // on stairs (the tread after next), and the SEA swing leg saturates on such lifts (terrain
  // campaign, 40 paired seeds: 27.5 % crossed at 0.35, 52.5 % at 0.2 and 0.25, 55 % at 0.15)
  double reach = 0.2;
  double touchdown_speed = 0.3;       // m/s downward at the end of the landing, and after it
  // quintic references (zero acceleration at both ends of the rise and of the landing) instead
  // of the cubic rise and cubic landing (acceleration steps at the phase switches)
  bool quintic = false;
  // m: (not in the paper) when the planned footstep lies farther than this sideways from the
  // lift-off point (a push's recovery step), the landing starts as soon as the step is planned,
  // not at the end of the lifting (the nominal switch time is kept): the foot has the rest of the
  // lifting as well to travel. < 0: off.
  double early_landing_travel = -1.0;
  // (not in the paper; with early_landing_travel) the step is also planned when the lifting starts;
  // where that plan is already wider than early_landing_travel (a push's recovery step), x and y
  // move toward it while the foot rises, over the whole swing, and the nominal plan at
  // plan_fraction starts the landing from there. Undisturbed steps are never that wide and rise
  // as before.
  bool plan_at_liftoff = false;
  // m: (not in the paper) the landing path clears the perceived ground: where the swing foot,
  // moving along x, y and z together, would pass closer than this above ground higher than its
  // landing point (an edge it steps down from or up onto), the horizontal motion leads: it ends
  // at 85, 70 or 55 % of the landing (the first that clears; else the one that clears most) while
  // z keeps the whole landing. Checked when a landing segment starts (16 samples). The lifting
  // clears by as much sideways: a foot lifting off closer than this (plus its radius) to ground
  // higher than its own (the riser it stands beside) moves away from it over the first half of
  // the lifting while it rises. < 0: off.
  double path_clearance = -1.0;
};

// the phase-space planner and what it is given
struct StepPlanningOptions {
  PlannerParams params;               // params.dual_time: the double support the CoM coasts through
  double com_height = -1.0;           // m: CoM above the smoothed ground (< 0: as at release)
  // the next pivot's height: the map's ground at the planned footstep (a second plan where it
  // differs from the smoothed ground under the CoM by more than 5 mm); false: the smoothed ground
  bool pivot_at_footstep = true;
  double goal_speed = 0.0;            // m/s: the goal moves along x at this speed after release
  double goal_x_end = 0.0;            // m: ... until it reaches this x (with goal_speed > 0)
};

// the state estimator (Appendix C)
struct WalkingEstimatorOptions {
  std::vector<Eigen::Vector3d> led_pattern;  // torso LEDs in the torso frame
  double lambda = 1.0;
  bool use_truth_state = false;
  // s after touchdown during which the landed foot is not used as a rest point by the estimator
  // (the foot is still settling: impact bounce and slip); the old stance foot carries the estimate
  double settle_time = 0.0;
};

struct WalkingOptions {
  std::string urdf;
  Eigen::VectorXd armature;
  WalkingTiming timing;
  SwingOptions swing;
  StepPlanningOptions planner;
  WalkingEstimatorOptions estimator;
  // the ground as perceived (an empty map: flat at 0), and what is derived from it
  HeightMap terrain;
  TerrainOptions terrain_options;
  // task gains (Table I): dual [com_z, yaw, pitch, roll], single [com_z, pitch, roll, foot x, y, z]
  TaskGains dual_gains, single_gains;
  Eigen::VectorXd torque_limit_stance;  // per joint (model order), applied in every phase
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

  static constexpr int kTelemetry = 55;
  static const char* telemetryName(int i);
  const Eigen::Matrix<double, kTelemetry, 1>& telemetry() const { return telemetry_; }
  int steps() const { return steps_; }
  const FaultLog* faultLog() const noexcept override { return &monitor_.log(); }
  bool safeState() const { return monitor_.safe(); }

 private:
  void enter(WalkPhase phase, double time) noexcept;
  void swingReference(double time, Task& swing) noexcept;
  void planStep(double time) noexcept;
  void shapeLanding() noexcept;           // the landing segment's xy_fraction_ (path_clearance)
  void shapeLifting() noexcept;           // lift_shift_: away from a riser beside the lift-off point
  // the landing segment's reference along axis k, ts s into a segment of T s
  double landingAxis(int k, double T, double ts, double& vel, double& acc) const noexcept;
  bool disturbed(double time) noexcept;  // the CoM velocity has left the last plan's prediction
  bool restep() const noexcept;          // the capture point is outside the foot that has just landed
  // the capture point is outward of the stance foot (abort_margin) and aborting the step (t s into
  // the lift transition or the lifting) leaves the stance foot's own step the smaller outward velocity
  bool abortStep(double t) const noexcept;
  // the lateral capture point's offset outward (side ±1) of a foot, and ω = √(g/h) above that foot
  double captureOutward(int foot_frame, double side, double& omega) const noexcept;
  // the landing starts now, from the lifting reference's position, velocity and acceleration,
  // ending landing_end s on (landing_target_ set; the wide step's early landing, an aborted step)
  void landFromLifting(double time, double landing_end) noexcept;
  // the leg odometry's and the motion capture's base velocities differ by more than bound (> 0),
  // the robot planning from the estimate (replan_consistency, restep_consistency)
  bool odometryDisagrees(double bound) const noexcept;
  // the planned footstep lies farther sideways than early_landing_travel from the lift-off point
  bool wideStep() const noexcept { return std::abs(landing_target_[1] - lift_start_[1]) > opt_.swing.early_landing_travel; }
  int swingFootFrame() const { return swing_left_ ? lfoot_ : rfoot_; }
  int stanceFootFrame() const { return swing_left_ ? rfoot_ : lfoot_; }

  WalkingOptions opt_;
  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<StateSource> state_;
  std::unique_ptr<WboscController> dual_, single_left_, single_right_;  // single_left_: left foot is the stance
  std::unique_ptr<Terrain> terrain_;   // the perceived ground; its comSurface() is the CoM surface
  std::unique_ptr<PrismaticInvertedPendulum> pip_;
  std::unique_ptr<PhaseSpacePlanner> planner_;
  int lfoot_ = 0, rfoot_ = 1;
  WalkPhase phase_ = WalkPhase::kStartup;
  double phase_start_ = 0.0, landing_end_ = 0.0, touchdown_time_ = -1.0, last_plan_ = 0.0;
  // the landing polynomial's start (s after the landing began) and state there (re-plans move it)
  double segment_start_ = 0.0;
  double early_ = 0.0;                // s of the lifting the landing took over (early_landing_travel)
  double xy_fraction_ = 1.0;          // of the landing segment over which x, y move (path_clearance)
  Eigen::Vector2d lift_shift_ = Eigen::Vector2d::Zero();  // m: the lifting's sideways move (path_clearance)
  Eigen::Vector2d lift_lead_ = Eigen::Vector2d::Zero();   // m: toward a wide step's lift-off plan (plan_at_liftoff)
  bool leading_ = false;
  Eigen::Vector3d segment_velocity_ = Eigen::Vector3d::Zero(), segment_acceleration_ = Eigen::Vector3d::Zero();
  int landed_foot_ = -1;
  bool swing_left_ = false, planned_ = false, released_ = false, started_ = false;
  int steps_ = 0, aborts_ = 0;
  bool aborted_ = false;              // this landing puts an aborted step down (no re-plan, no re-step)
  bool abort_used_ = false;           // at most one abort between two double supports
  Eigen::Vector3d lift_start_ = Eigen::Vector3d::Zero(), landing_start_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d landing_target_ = Eigen::Vector3d::Zero(), touchdown_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d transition_force_ = Eigen::Vector3d::Zero();
  double com_height_ = 0.8, yaw_ref_ = 0.0, lift_clearance_ = 0.0;
  PlanResult plan_;
  PipState plan_state_;               // the CoM state the last plan started from (at last_plan_)
  Eigen::Vector3d plan_pivot_ = Eigen::Vector3d::Zero();
  double last_check_ = 0.0;
  Eigen::VectorXd tau_;
  FaultMonitor monitor_;
  SensorReadings clean_;              // this tick's readings after the fault checks
  JointVector last_torque_;           // the previous tick's command (torque tracking check)
  Eigen::Matrix<double, kTelemetry, 1> telemetry_ = Eigen::Matrix<double, kTelemetry, 1>::Zero();
};

}  // namespace wbosc
