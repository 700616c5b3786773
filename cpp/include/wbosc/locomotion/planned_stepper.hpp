// PlannedStepper: the stepping protocol both built-in strategies share (robot side; world frame,
// m, s). A derived strategy gives the rules: where and when a step lands (plan), whether the other
// foot should lift instead or the lifted foot go back down (an aborted step), whether a landing
// under way takes a new segment (a re-plan), and whether the landed foot steps again; this base
// turns them into the decisions of a step (step_strategy.hpp):
//   kDualSupport:   a new step (at most one abort between two double supports);
//   kLiftTransition: the other foot lifts instead (kSwapFeet) where swapInLiftTransition;
//   kLiftoff:       with ReplanOptions::plan_at_liftoff (and early_landing_travel >= 0), a plan now;
//                   a wide step (farther sideways from the lift-off point than early_landing_travel)
//                   leads while the foot rises (kLead), else kPlan announces the target;
//   kLifting:       where abortInLifting, the foot back down at its lift-off point over
//                   FootChoiceOptions::abort_landing (kLandNow; no re-plan, no re-step after it);
//                   at plan_fraction of the lifting the plan (once): kPlan, or for a wide step the
//                   landing at once (kLandNow, the nominal switch time kept);
//   kLandingStart:  the plan if none was made yet;
//   kLanding:       kRetarget where replanInLanding;
//   kTouchdown:     step_again where restep.
#pragma once

#include <Eigen/Core>

#include <cmath>

#include "wbosc/locomotion/foothold_filter.hpp"
#include "wbosc/locomotion/step_strategy.hpp"
#include "wbosc/locomotion/walking_options.hpp"

namespace wbosc {

class PlannedStepper : public StepStrategy {
 public:
  StepDecision decide(const StepContext& c) noexcept final;
  int aborts() const noexcept final { return aborts_; }

 protected:
  // terrain: the perceived ground (outlives this); foot_radius: the contact sphere's (m)
  PlannedStepper(const WalkingTiming& timing, const ReplanOptions& replanning, const FootChoiceOptions& foot_choice,
                 const Terrain& terrain, double foot_radius, bool pivot_at_footstep)
      : timing_(timing), replan_(replanning), choice_(foot_choice), foothold_(terrain, foot_radius, pivot_at_footstep) {}

  // ---- the rules (each bounded, allocation-free)
  // target_ and landing_end_ (s after the landing phase begins) from the state now; planned_ true
  virtual void plan(const StepContext& c) noexcept = 0;
  virtual bool swapInLiftTransition(const StepContext& c) noexcept = 0;
  virtual bool abortInLifting(const StepContext& c) noexcept = 0;
  // in the landing, before touchdown: true with target_ and landing_end_ the new segment's
  virtual bool replanInLanding(const StepContext& c) noexcept = 0;
  virtual bool restep(const StepContext& c) const noexcept = 0;

  StepDecision withTarget(StepDecision::Action a, double landing_end) const noexcept;
  bool wideStep(const StepContext& c) const noexcept {
    return std::abs(target_[1] - c.lift_start[1]) > replan_.early_landing_travel;
  }

  WalkingTiming timing_;
  ReplanOptions replan_;
  FootChoiceOptions choice_;
  FootholdFilter foothold_;
  // this step
  bool planned_ = false, leading_ = false;
  bool aborted_ = false;     // this landing puts an aborted step down (no re-plan, no re-step)
  bool abort_used_ = false;  // at most one abort between two double supports
  double early_ = 0.0;       // s of the lifting the landing took over (a wide step)
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();
  double landing_end_ = 0.0;
  int aborts_ = 0;

 private:
  StepDecision onLiftoff(const StepContext& c) noexcept;
  StepDecision onLifting(const StepContext& c) noexcept;
};

}  // namespace wbosc
