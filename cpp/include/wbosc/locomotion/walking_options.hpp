// The options of the stepping experiments (robot side): the phases' timing, the phase-space
// stepper's re-planning and foot-choice rules, the swing foot's path, the planner and what it is
// given, the estimator, and the behaviour that holds them (walking_behavior.hpp). Units: m, s,
// m/s unless said; every default here is the library's only default (robots/hume.toml sets
// Hume's values by these names).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <string>
#include <vector>

#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/qp_controller.hpp"
#include "wbosc/planning/phase_space_planner.hpp"
#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

struct TaskGains {
  Eigen::VectorXd kp, ki, kd;
};

// Table II's phase durations, and when the robot is released (s)
struct WalkingTiming {
  double transition = 0.024, lifting = 0.145, landing = 0.15, dual_support = 0.016;
  double max_late = 0.1;              // the landing may overrun this long before the step is forced
  double release_time = 0.3;          // the robot takes its first step after this time
};

// When the phase-space stepper plans the step and plans it again (s, m/s, m)
struct ReplanOptions {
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
  double replan_until = 0.06;         // s before the nominal switch: the last re-plan
  // m/s: no re-plan while the leg odometry's base velocity and the motion capture's disagree by
  // more than this (StateEstimator::velocityInnovation(), horizontal): the velocity that left the
  // prediction is then the odometry's error (a frozen encoder before it is flagged), not a push.
  // 0 (or below): no check; nor with estimator.use_truth_state. Between motion-capture frames
  // (and through a dropout or an outage) the check uses the last frame's value.
  double replan_consistency = 0.0;
  // m: (not in the paper) when the planned footstep lies farther than this sideways from the
  // lift-off point (a push's recovery step), the landing starts as soon as the step is planned,
  // not at the end of the lifting (the nominal switch time is kept): the foot has the rest of the
  // lifting as well to travel. < 0: off.
  double early_landing_travel = -1.0;
  // (not in the paper; with early_landing_travel) the step is also planned when the lifting starts;
  // where that plan is already wider than early_landing_travel (a push's recovery step), x and y
  // move toward it while the foot rises, over the whole swing, and the nominal plan at
  // plan_fraction starts the landing from there. Undisturbed steps are never that wide.
  bool plan_at_liftoff = false;
};

// Which foot steps next: the re-step and the step abort of the phase-space stepper (m, m/s, s)
struct FootChoiceOptions {
  // m (not in the paper): at the end of the landing transition, when the lateral capture point
  // y + ẏ/ω (ω = √(g/h), h the CoM's height above the foot) lies outside the foot that has just
  // landed by more than this, the same foot steps again instead of the other (which could only
  // land beside it: no crossing). < 0: off, the feet alternate (the paper).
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
  // m: the pendulum height h these rules and the DCM stepper's law use is at least this (a guard
  // for a CoM estimate sinking to the foot); > 0, below the robot's standing CoM height
  double min_pendulum_height = 0.3;
};

// The DCM stepper's footstep and timing law (dcm_stepper.hpp, docs/stepping.md; m, s, weights in
// the units that make each cost term dimensionless)
struct DcmOptions {
  double step_width = 0.12;           // m: the nominal lateral distance between the feet
  // the goal: the nominal step along x is the goal's own speed times the step period plus
  // goal_gain times the DCM's distance from the goal, this part at most max_goal_step (m) per step;
  // along y goal_gain times the gait's centre line's distance from goal_y, as much at most
  double goal_gain = 0.1;
  double max_goal_step = 0.05;
  // the footstep and switch time minimise
  //   offset_weight |b − b_nom|² + step_weight |u − u_nom|² + timing_weight (T − T_nom)²
  // (b: the DCM's offset from the footstep u when it becomes the pivot; u_nom: the stance foot plus
  // the nominal step; T: the switch time), u within the planner's reach box (PlannerParams)
  double offset_weight = 1000.0;      // 1/m²
  double step_weight = 1.0;           // 1/m²
  double timing_weight = 400.0;       // 1/s²; < 0: no timing adaptation (the nominal switch)
  double min_landing = 0.08;          // s: the landing phase's shortest ...
  double max_landing = 0.22;          // s: ... and longest duration
  int timing_samples = 12;            // switch times sampled over the window, then golden section
  int timing_refinements = 10;
  // in the landing, the step is solved again every ReplanOptions::replan_period s (until
  // replan_until s before the switch, not while the velocity estimate is flagged or the odometry
  // and the motion capture disagree: replan_consistency); the landing takes a new segment where the
  // footstep moved more than retarget_step (m) or the switch more than retarget_time (s)
  double retarget_step = 0.01;
  double retarget_time = 0.01;
};

// the swing foot's path: a rise at fixed x, y to an apex, then a polynomial to the landing point
struct SwingOptions {
  double lift_height = 0.06;          // m: apex above the lift-off ground, at least
  double clearance = 0.02;            // m: and at least this above the highest ground within reach
  // m: "within reach": ±reach along x, ±lateral_reach along y of lift-off (about the swing's own
  // travel: a larger reach lifts the foot for ground a step or two ahead)
  double reach = 0.2;
  double lateral_reach = 0.05;
  // s: a landing segment (the landing, or a re-target's new segment) lasts at least this long,
  // even where the planned touchdown is sooner (the foot then touches down late); > 0
  double min_landing_duration = 0.05;
  double touchdown_speed = 0.3;       // m/s downward at the end of the landing, and after it
  // quintic references (zero acceleration at both ends of the rise and of the landing) instead
  // of the cubic rise and cubic landing (acceleration steps at the phase switches)
  bool quintic = false;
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

// the goal's x (m) `elapsed` s after the release, and its speed then (m/s)
inline double goalX(const StepPlanningOptions& p, double elapsed) noexcept {
  const double x = p.params.goal_x + p.goal_speed * elapsed;
  return p.goal_speed > 0 ? std::min(x, p.goal_x_end) : x;
}
inline double goalSpeed(const StepPlanningOptions& p, double elapsed) noexcept {
  return p.goal_speed > 0 && p.params.goal_x + p.goal_speed * elapsed < p.goal_x_end ? p.goal_speed : 0.0;
}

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
  // the feet: URDF frames (links or fixed joints) of the left and the right point foot, the
  // contact points of every controller and the estimator's rest points (two different frames of
  // the URDF, else std::invalid_argument naming the option)
  std::string left_foot = "lfoot", right_foot = "rfoot";
  std::string step_strategy = "phase_space";  // which foot steps, where and when: "phase_space" | "dcm"
  // the dual support's internal-force reference F_int,ref: "reference" (0 N, the default: no
  // squeeze between the feet), "statics" (the paper's method 1) or "qp" (method 2, the
  // contact-force QP; method 1 where it fails); unknown: invalid_argument (docs/equations.md)
  std::string internal_force_method = "reference";
  // the whole-body controller of every phase: "wbosc" (the paper's WboscController, contact
  // switching by the transition-force ramp) or "qp" (QpController: friction cones and torque
  // limits as constraints, contact switching by bounding the lifting or landing foot's normal
  // force over the transitions); unknown: invalid_argument
  std::string controller = "wbosc";
  QpControllerOptions qp;             // with controller = "qp" (its dt and torque_limit are the behaviour's)
  double friction = 0.8;              // the feet's Coulomb friction as the controllers assume it (their cones)
  Eigen::VectorXd armature;
  WalkingTiming timing;
  ReplanOptions replanning;
  FootChoiceOptions foot_choice;
  DcmOptions dcm;                     // with step_strategy = "dcm"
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

}  // namespace wbosc
