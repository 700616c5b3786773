#include "wbosc/locomotion/planned_stepper.hpp"

namespace wbosc {

StepDecision PlannedStepper::withTarget(StepDecision::Action a, double landing_end) const noexcept {
  StepDecision d;
  d.action = a;
  d.target = target_;
  d.landing_end = landing_end;
  return d;
}

StepDecision PlannedStepper::decide(const StepContext& c) noexcept {
  using A = StepDecision::Action;
  StepDecision d;
  switch (c.event) {
    case StepEvent::kDualSupport:
      aborted_ = abort_used_ = false;
      break;
    case StepEvent::kLiftTransition:
      if (!abort_used_ && swapInLiftTransition(c)) {
        ++aborts_;
        abort_used_ = true;
        d.action = A::kSwapFeet;
      }
      break;
    case StepEvent::kLiftoff:
      return onLiftoff(c);
    case StepEvent::kLifting:
      return onLifting(c);
    case StepEvent::kLandingStart:
      if (!planned_) plan(c);
      return withTarget(A::kPlan, landing_end_);
    case StepEvent::kLanding:
      if (!aborted_ && replanInLanding(c)) return withTarget(A::kRetarget, landing_end_);
      break;
    case StepEvent::kTouchdown:
      d.step_again = !aborted_ && restep(c);
      break;
  }
  return d;
}

StepDecision PlannedStepper::onLiftoff(const StepContext& c) noexcept {
  using A = StepDecision::Action;
  planned_ = leading_ = false;
  early_ = 0.0;
  landing_end_ = timing_.landing;
  if (!replan_.plan_at_liftoff || replan_.early_landing_travel < 0.0) return {};
  // a push's recovery step is known now: where it is already wide, the foot leads toward it
  plan(c);
  planned_ = false;  // the plan at plan_fraction still runs
  if (wideStep(c)) {
    leading_ = true;
    return withTarget(A::kLead, landing_end_);
  }
  return withTarget(A::kPlan, landing_end_);
}

StepDecision PlannedStepper::onLifting(const StepContext& c) noexcept {
  using A = StepDecision::Action;
  if (!abort_used_ && abortInLifting(c)) {
    // put the foot back down at its lift-off point, soon; the stance foot steps next
    ++aborts_;
    aborted_ = abort_used_ = planned_ = true;
    early_ = 0.0;
    target_ = foothold_.landingPoint(c.lift_start.head<2>());
    landing_end_ = choice_.abort_landing;
    return withTarget(A::kLandNow, landing_end_);
  }
  const double t = c.phase_time;
  if (planned_ || t < replan_.plan_fraction * timing_.lifting) return {};
  plan(c);
  if (replan_.early_landing_travel >= 0.0 && t < timing_.lifting && (leading_ || wideStep(c))) {
    // a wide step: the landing starts now, from the lifting reference's state
    early_ = timing_.lifting - t;
    landing_end_ += early_;  // from now, when the landing begins
    return withTarget(A::kLandNow, landing_end_);
  }
  return withTarget(A::kPlan, landing_end_);
}

}  // namespace wbosc
