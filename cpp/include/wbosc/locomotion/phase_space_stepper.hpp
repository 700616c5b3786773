// PhaseSpaceStepper: the paper's step strategy (Sec. V) and this project's rules beyond it
// (robot side; world frame, m, m/s, s). Behind the StepStrategy interface (step_strategy.hpp):
//   where:  the phase-space planner (planning/phase_space_planner.hpp) on the prismatic inverted
//           pendulum over the perceived CoM surface, once the lifting reaches plan_fraction of
//           its length, for the nominal switch; the footstep through the FootholdFilter;
//   a push: re-planned in the landing while the CoM velocity leaves the plan's own prediction
//           (ReplanOptions); a wide step planned at lift-off leads while the foot rises
//           and starts its landing as soon as it is planned (early_landing_travel,
//           plan_at_liftoff);
//   which:  the feet alternate; the foot that has just landed steps again when the lateral
//           capture point lies outside it (restep_margin); a step whose foot could only land
//           beside the stance foot is aborted where the linear pendulum says the stance foot's own
//           step then meets the smaller CoM velocity (FootChoiceOptions).
// The look-ahead of the re-step and the abort is the planner's linear pendulum in closed form
// (linearPendulumFlow, velocityReversalStep): one model of the physics.
#pragma once

#include <Eigen/Core>

#include "wbosc/locomotion/foothold_filter.hpp"
#include "wbosc/locomotion/planned_stepper.hpp"
#include "wbosc/locomotion/walking_options.hpp"
#include "wbosc/planning/phase_space_planner.hpp"

namespace wbosc {

class PhaseSpaceStepper final : public PlannedStepper {
 public:
  // terrain: the perceived ground (its comSurface() is the pendulum's surface); outlives this
  PhaseSpaceStepper(const WalkingTiming& timing, const ReplanOptions& replanning, const FootChoiceOptions& foot_choice,
                    const StepPlanningOptions& planner, double foot_radius, const Terrain& terrain);
  const StepPlanRecord& lastPlan() const noexcept override { return record_; }
  const char* name() const noexcept override { return "phase_space"; }

  // ---- the rules, each a function of the context (public for unit tests on hand-built states)
  // the lateral capture point's offset outward (side ±1) of a foot at `foot` (m), and ω = √(g/h)
  // above that foot
  double captureOutward(const StepContext& c, const Eigen::Vector3d& foot, double side, double& omega) const noexcept;
  // the capture point is outside the foot that has just landed (restep_margin)
  bool restep(const StepContext& c) const noexcept override;
  // the capture point is outward of the stance foot (abort_margin) and aborting the step leaves
  // the stance foot's own step the smaller CoM velocity
  bool abortStep(const StepContext& c) const noexcept;
  // the odometry and the motion capture disagree by more than bound (> 0)
  static bool odometryDisagrees(const StepContext& c, double bound) noexcept { return wbosc::odometryDisagrees(c, bound); }

 private:
  void plan(const StepContext& c) noexcept override;  // target_, landing_end_, record_ from the state now
  // the abort: in the lift transition the other foot lifts, in the lifting this one goes back down
  bool swapInLiftTransition(const StepContext& c) noexcept override { return abortStep(c); }
  bool abortInLifting(const StepContext& c) noexcept override { return abortStep(c); }
  bool replanInLanding(const StepContext& c) noexcept override;
  bool disturbed(const StepContext& c) noexcept;  // the CoM velocity has left the last plan's prediction

  StepPlanningOptions planning_;
  const Terrain* terrain_;
  PrismaticInvertedPendulum pip_;
  PhaseSpacePlanner planner_;
  // the last plan: its state, pivot and time (the re-plan's prediction)
  PlanResult plan_;
  PipState plan_state_;
  Eigen::Vector3d plan_pivot_ = Eigen::Vector3d::Zero();
  double last_plan_ = 0.0, last_check_ = 0.0;
  StepPlanRecord record_;
};

}  // namespace wbosc
