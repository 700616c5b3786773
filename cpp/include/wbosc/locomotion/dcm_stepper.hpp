// DcmStepper: footstep and step timing from the divergent component of motion (DCM), the field's
// capture-point stepping (Englsberger, Ott, Albu-Schäffer 2015), with step-timing adaptation as
// in Khadiv et al. 2020 ("Walking control based on step timing adaptation", IEEE T-RO 36(3)),
// adapted to point feet (robot side; world frame, m, m/s, s). Behind the StepStrategy interface
// (step_strategy.hpp); the equations are in docs/stepping.md.
//
// The linear inverted pendulum on the stance foot u, ω = √(g/h) (h: the CoM above the ground under
// the stance foot): the DCM ξ = x + ẋ/ω diverges as ξ̇ = ω (ξ − u). A point foot has no ankle
// torque: the centre of pressure is the foot, so the only input is where and when the next foot
// lands. After each touchdown the CoM coasts through the double support for
// PlannerParams::dual_time (t_c) before the new foot becomes the pivot, as in the planner.
//   b_nom:  the DCM's offset from the new pivot when it becomes the pivot, on the periodic gait of
//           steps L along x (the goal's speed times the period, plus DcmOptions::goal_gain times the
//           DCM's distance from the goal, at most max_goal_step) with the feet step_width apart,
//           from the step-to-step map of the pendulum and the coast (nominalOffset);
//   where:  the footstep u minimises offset_weight |ξ(T) − u − b_nom|² + step_weight |u − u_nom|²
//           (closed form per axis), then the planner's reach box (reachableStep), then the
//           FootholdFilter (edges, drops, the landing point);
//   when:   the switch time T in the landing's window [min_landing, max_landing] minimises that cost
//           plus timing_weight (T − T_nom)² (timing_samples samples, then golden section);
//   a push: solved again in the landing every ReplanOptions::replan_period; a new landing segment
//           where the footstep or the switch moved (retarget_step, retarget_time); a wide step leads
//           and lands early as the phase-space stepper's (ReplanOptions::early_landing_travel,
//           plan_at_liftoff);
//   which:  the feet alternate; the foot that has just landed steps again when the lateral DCM lies
//           outside it (FootChoiceOptions::restep_margin). Where the DCM lies outward of the stance
//           foot (abort_margin): in the lift transition the other foot lifts instead where the
//           solution with the feet swapped has the smaller cost; in the lifting the foot goes back
//           down at its lift-off point (abort_landing) where the stance foot's own step then
//           has the smaller cost than after this foot lands beside it. Once per double support.
#pragma once

#include <Eigen/Core>

#include "wbosc/locomotion/foothold_filter.hpp"
#include "wbosc/locomotion/planned_stepper.hpp"
#include "wbosc/locomotion/walking_options.hpp"

namespace wbosc {

class DcmStepper final : public PlannedStepper {
 public:
  // terrain: the perceived ground; outlives this
  DcmStepper(const WalkingTiming& timing, const ReplanOptions& replanning, const FootChoiceOptions& foot_choice,
             const StepPlanningOptions& planner, const DcmOptions& dcm, double foot_radius, const Terrain& terrain);
  const StepPlanRecord& lastPlan() const noexcept override { return record_; }
  const char* name() const noexcept override { return "dcm"; }

  // ---- the law, each a function of its inputs (public for unit tests on hand-built states)
  struct Solution {
    Eigen::Vector2d footstep = Eigen::Vector2d::Zero();   // before the foothold filter
    double time_to_switch = 0.0;                          // s from now
    double cost = 0.0;
    double offset_error = 0.0;                            // m: |ξ(T) − u − b_nom|
    bool clamped = false;                                 // the reach box moved the footstep
    Eigen::Vector2d com_switch = Eigen::Vector2d::Zero(), velocity_switch = Eigen::Vector2d::Zero();
    Eigen::Vector2d dcm = Eigen::Vector2d::Zero();        // ξ when the footstep becomes the pivot
    double goal_x = 0.0;
    int evaluations = 0;
  };
  // the footstep for the swing foot on swing_side (±1, +1 left) of `stance` (the foot sphere's
  // centre), the switch t_min..t_max s from now (t_nom nominal; t_min = t_max: fixed timing)
  Solution solve(const StepContext& c, const Eigen::Vector3d& stance, int swing_side, double t_min, double t_nom,
                 double t_max) const noexcept;
  // the DCM offset (x, y) from a new pivot on side pivot_side (±1) of the periodic gait with steps
  // of step_x along x and drift_y along y, feet step_width apart (m)
  Eigen::Vector2d nominalOffset(double omega, double step_x, double drift_y, int pivot_side) const noexcept;
  // the lateral DCM lies outside the foot that has just landed (restep_margin)
  bool restep(const StepContext& c) const noexcept override;
  // the other foot should lift instead (in the lift transition)
  bool swapFeet(const StepContext& c) const noexcept;
  // the lifted foot should go back down at its lift-off point (in the lifting)
  bool abortStep(const StepContext& c) const noexcept;

 private:
  double omegaAt(const StepContext& c, const Eigen::Vector3d& foot) const noexcept;
  // the context when the next step begins: the CoM flowed about `pivot` for `duration`, then
  // the coast; `landed` is then the stance foot, `pivot` the foot that swings
  StepContext after(const StepContext& c, const Eigen::Vector3d& pivot, const Eigen::Vector3d& landed,
                    double duration) const noexcept;
  // the step solved with the landing's window, its lifting beginning `before` s from now
  Solution stepAfter(const StepContext& c, const Eigen::Vector3d& stance, int swing_side, double before) const noexcept;
  // the abort rules apply (abort_margin, restep_consistency) and the DCM lies outward of the stance foot
  bool outwardOfStance(const StepContext& c) const noexcept;
  Solution evaluate(const StepContext& c, const Eigen::Vector3d& stance, int swing_side, double omega, double t,
                    double t_nom) const noexcept;
  void plan(const StepContext& c) noexcept override;  // target_, landing_end_, record_ from the state now
  bool swapInLiftTransition(const StepContext& c) noexcept override { return swapFeet(c); }
  bool abortInLifting(const StepContext& c) noexcept override { return abortStep(c); }
  bool replanInLanding(const StepContext& c) noexcept override;

  StepPlanningOptions planning_;
  DcmOptions dcm_;
  double gravity_ = 9.81;
  double last_check_ = 0.0;
  StepPlanRecord record_;
};

}  // namespace wbosc
