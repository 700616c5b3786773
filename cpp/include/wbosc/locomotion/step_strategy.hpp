// Step strategies: which foot steps, where it lands and when (robot side; world frame, m, m/s, s).
//
// WalkingBehavior runs the phases (dual support -> lift transition -> lifting -> landing ->
// landing transition), the controllers, the transition forces, the swing trajectory and the fault
// shell; at each stepping event it hands a StepStrategy a StepContext (the estimated state, the
// feet, the phase and the time in it) and carries out the StepDecision it returns. A strategy
// holds its own state between events (the last plan, whether this step was aborted, ...) and no
// reference into the behaviour; it must not allocate or throw in decide() (real-time tick).
//
// Events, in the order of a step:
//   kLiftTransition  each tick of the lift transition      -> kSwapFeet: the other foot lifts instead
//   kLiftoff         entering the lifting                   -> kLead: x, y move toward target while rising
//   kLifting         each tick of the lifting               -> kPlan: the landing target (the landing
//                                                             starts at the lifting's end), or
//                                                             kLandNow: the landing starts now
//   kLandingStart    entering the landing (no kPlan yet)    -> kPlan
//   kLanding         each landing tick before touchdown     -> kRetarget: a new landing segment from
//                                                             the reference's state now
//   kTouchdown       at the end of the landing transition   -> step_again: the same foot steps next
//   kDualSupport     entering the dual support              (reset per-step state)
// Timing: StepDecision::landing_end is when the landing should end, in s after the landing phase
// begins (a kLandNow landing begins at once). The behaviour ends the landing at touchdown (after
// 30 % of it) or landing_end + WalkingTiming::max_late s.
//
// Implementations: PhaseSpaceStepper (phase_space_stepper.hpp: the paper's planner and its
// re-planning, re-step and abort rules) and DcmStepper (dcm_stepper.hpp: the divergent component
// of motion with step timing adaptation). docs/stepping.md shows how to add another.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace wbosc {

class Terrain;

enum class WalkPhase : int { kStartup = 0, kDual = 1, kLiftTransition = 2, kLifting = 3, kLanding = 4, kLandTransition = 5 };

enum class StepEvent : int { kLiftTransition, kLiftoff, kLifting, kLandingStart, kLanding, kTouchdown, kDualSupport };

struct StepContext {
  StepEvent event = StepEvent::kDualSupport;
  double time = 0.0;                   // s (robot clock)
  WalkPhase phase = WalkPhase::kDual;
  double phase_time = 0.0;             // s since the phase began
  bool swing_left = false;             // the foot that swings this step (or is about to lift)
  Eigen::Vector3d com = Eigen::Vector3d::Zero(), com_velocity = Eigen::Vector3d::Zero();  // estimated
  Eigen::Vector3d stance_foot = Eigen::Vector3d::Zero();  // foot sphere centres (estimated)
  Eigen::Vector3d swing_foot = Eigen::Vector3d::Zero();
  Eigen::Vector3d lift_start = Eigen::Vector3d::Zero();   // the swing foot's centre at lift-off
  bool swing_contact = false;          // the swing foot's contact switch (after the fault checks)
  // m/s: horizontal |v_odometry − v_mocap| of the estimator (StateEstimator::velocityInnovation);
  // 0 when the robot is given the true state
  double odometry_disagreement = 0.0;
  bool velocity_faulted = false;       // the fault monitor flags a sensor the velocity estimate rests on
};

struct StepDecision {
  enum class Action : int { kNone, kSwapFeet, kLead, kPlan, kLandNow, kRetarget };
  Action action = Action::kNone;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  // landing point (foot centre), or the lead's target
  double landing_end = 0.0;            // s after the landing phase begins (kPlan, kLandNow, kRetarget)
  bool step_again = false;             // kTouchdown: the foot that has just landed steps next
};

// What the last plan was (telemetry; zero before the first)
struct StepPlanRecord {
  double time = 0.0;                   // s: when it was made
  Eigen::Vector2d footstep = Eigen::Vector2d::Zero();
  double switch_x = 0.0, switch_dx = 0.0, switch_y = 0.0, switch_dy = 0.0;  // predicted CoM at the switch
  int iterations = 0;
  bool clamped = false;
  double extension = 0.0, timing_shift = 0.0;  // s
  double goal_x = 0.0;                 // m: the goal it was made for
};

// ω = √(g/h) of the linear pendulum on a foot sphere of radius r centred at `foot`, h the CoM's
// height above the ground under that foot, at least h_min (m; FootChoiceOptions::min_pendulum_height)
inline double pendulumOmega(const StepContext& c, const Eigen::Vector3d& foot, double r, double g, double h_min) noexcept {
  return std::sqrt(g / std::max(c.com[2] - (foot[2] - r), h_min));
}
// The lateral capture point's (the DCM's) offset outward (side ±1) of that foot,
// side (y + ẏ/ω − y_foot) (m), and its omega
inline double lateralCaptureOutward(const StepContext& c, const Eigen::Vector3d& foot, double side, double r, double g,
                                    double h_min, double& omega) noexcept {
  omega = pendulumOmega(c, foot, r, g, h_min);
  return side * (c.com[1] + c.com_velocity[1] / omega - foot[1]);
}
// the odometry and the motion capture disagree by more than bound (> 0; m/s)
inline bool odometryDisagrees(const StepContext& c, double bound) noexcept {
  return bound > 0.0 && c.odometry_disagreement > bound;
}
// The re-step rule (FootChoiceOptions): at touchdown, the lateral capture point lies outside the
// foot that has just landed (this step's swing foot) by more than margin (< 0: never), unless the
// odometry and the motion capture disagree by more than consistency (the velocity the decision
// rests on is then a touchdown bounce's)
inline bool captureOutsideLandedFoot(const StepContext& c, double margin, double consistency, double r,
                                     double g, double h_min) noexcept {
  if (margin < 0.0 || odometryDisagrees(c, consistency)) return false;
  double omega;
  return lateralCaptureOutward(c, c.swing_foot, c.swing_left ? 1.0 : -1.0, r, g, h_min, omega) > margin;
}

class StepStrategy {
 public:
  virtual ~StepStrategy() = default;
  // The decision for one event (see above). Real-time: bounded work, no allocation, no throw.
  virtual StepDecision decide(const StepContext& c) noexcept = 0;
  virtual const StepPlanRecord& lastPlan() const noexcept = 0;
  virtual int aborts() const noexcept { return 0; }  // steps aborted so far
  virtual const char* name() const noexcept = 0;
};

}  // namespace wbosc
