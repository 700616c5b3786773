#include "wbosc/locomotion/phase_space_stepper.hpp"

#include <algorithm>
#include <cmath>

#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

PhaseSpaceStepper::PhaseSpaceStepper(const WalkingTiming& timing, const ReplanOptions& replanning,
                                     const FootChoiceOptions& foot_choice, const StepPlanningOptions& planner,
                                     double foot_radius, const Terrain& terrain)
    : PlannedStepper(timing, replanning, foot_choice, terrain, foot_radius, planner.pivot_at_footstep),
      planning_(planner),
      terrain_(&terrain),
      pip_(terrain.comSurface()),
      planner_(pip_) {}

bool PhaseSpaceStepper::replanInLanding(const StepContext& c) noexcept {
  if (replan_.replan_velocity_error > 0.0 && !c.swing_contact && c.time - last_check_ >= replan_.replan_period &&
      c.phase_time <= timing_.landing + early_ - replan_.replan_until && disturbed(c)) {
    // re-plan from this state; the landing continues from the reference's state now
    plan(c);
    return true;
  }
  return false;
}

bool PhaseSpaceStepper::disturbed(const StepContext& c) noexcept {
  // the plan's own prediction of the CoM now: the pendulum on the stance foot from the state the
  // plan started from (bounded work: at most the landing's length in 4 ms RK4 steps)
  last_check_ = c.time;
  // a sensor the velocity estimate rests on is flagged (a frozen encoder's noisy substitute rate, a
  // rejected gyro sample): too uncertain to re-plan from. Not a distrusted contact switch: the
  // phase stands in for it as well as the switch did, and hard pushes raise that flag (latched)
  // in unfaulted runs, where re-planning is what recovers.
  if (c.velocity_faulted) return false;
  // the odometry and the motion capture disagree: the odometry is corrupted (not yet flagged)
  if (odometryDisagrees(c, replan_.replan_consistency)) return false;
  const PipState predicted = pip_.integrate(plan_state_, plan_pivot_[0], plan_pivot_[1], plan_pivot_[2], c.time - last_plan_);
  const Eigen::Vector3d& v = c.com_velocity;
  return std::hypot(v[0] - predicted.dx, v[1] - predicted.dy) > replan_.replan_velocity_error;
}

double PhaseSpaceStepper::captureOutward(const StepContext& c, const Eigen::Vector3d& foot, double side,
                                         double& omega) const noexcept {
  return lateralCaptureOutward(c, foot, side, foothold_.footRadius(), pip_.gravity(), choice_.min_pendulum_height, omega);
}

bool PhaseSpaceStepper::restep(const StepContext& c) const noexcept {
  return captureOutsideLandedFoot(c, choice_.restep_margin, choice_.restep_consistency, foothold_.footRadius(),
                                  pip_.gravity(), choice_.min_pendulum_height);
}

bool PhaseSpaceStepper::abortStep(const StepContext& c) const noexcept {
  if (choice_.abort_margin < 0.0 || odometryDisagrees(c, choice_.restep_consistency)) return false;
  const double side = c.swing_left ? -1.0 : 1.0;  // outward of the stance foot
  double w;
  if (captureOutward(c, c.stance_foot, side, w) <= choice_.abort_margin) return false;
  // Both ways on to the stance foot's own step, on the linear pendulum (from the state now; the
  // double-support phases coast, as the planner's dual_time): on, the swinging foot lands at the
  // nominal switch beside the stance foot (the reach box's inner bound) and along x where the
  // planner's reversal rule puts it (within ±max_step_x), and the stance foot then swings over
  // it; aborted, the swinging foot is down at its lift-off point after abort_landing (in the lift
  // transition: at once) and the stance foot swings over it. Abort where that leaves the smaller
  // CoM velocity when the stance foot lands (the smaller step it must take beyond the CoM): a
  // wide stance makes the aborted way's pivot far and its divergence fast, and a diagonal push
  // needs the swinging foot's step along x.
  const WalkingTiming& T = timing_;
  const PlannerParams& P = planning_.params;
  const double t = c.phase_time;
  const double coast = 2 * T.transition + T.dual_support, swing = T.lifting + T.landing;
  const Eigen::Vector2d foot = c.stance_foot.head<2>(), lifted = c.lift_start.head<2>();
  Eigen::Vector2d pa = c.com.head<2>(), va = c.com_velocity.head<2>(), pb = pa, vb = va;
  if (c.phase == WalkPhase::kLiftTransition) {
    linearPendulumFlow(pa, va, foot, w, std::max(0.0, T.transition - t) + swing);
    pb += vb * T.transition;  // the other foot's lift transition, the swinging one still down
  } else {
    linearPendulumFlow(pa, va, foot, w, std::max(0.0, T.lifting - t) + T.landing);
    linearPendulumFlow(pb, vb, foot, w, choice_.abort_landing);
    pb += vb * coast;
  }
  const double reach_x = velocityReversalStep(pa[0], va[0], w, std::max(P.t_prime_x, 1e-3));
  const Eigen::Vector2d beside(std::clamp(reach_x, pa[0] - P.max_step_x, pa[0] + P.max_step_x),
                               c.stance_foot[1] - side * P.min_foot_separation);
  pa += va * coast;
  linearPendulumFlow(pa, va, beside, w, swing);
  linearPendulumFlow(pb, vb, lifted, w, swing);
  return vb.norm() < va.norm();
}

void PhaseSpaceStepper::plan(const StepContext& c) noexcept {
  // time to the nominal switch (touchdown): the rest of the lifting phase plus the landing (when
  // the plan is only made on entering the landing, the landing alone)
  const double t_plan = c.phase_time;
  const WalkingTiming& T = timing_;
  const bool landing = c.phase == WalkPhase::kLanding;
  const double time_to_switch = landing ? std::max(0.0, T.landing + early_ - t_plan) : std::max(0.0, T.lifting - t_plan) + T.landing;
  const Eigen::Vector3d& com = c.com;
  const Eigen::Vector3d& vcom = c.com_velocity;
  const Eigen::Vector3d& stance = c.stance_foot;
  PlannerParams p = planning_.params;
  // adaptive step timing (off by default): the switch may come no sooner than the rest of the
  // lifting plus the shortest landing (planner.min_time_to_switch); the landing phase takes the shift
  const double rest_lifting = landing ? 0.0 : std::max(0.0, T.lifting - t_plan);
  p.min_time_to_switch = rest_lifting + planning_.params.min_time_to_switch;
  const double elapsed = std::max(0.0, c.time - T.release_time);
  p.goal_x = goalX(planning_, elapsed);
  const PipState now{com[0], vcom[0], com[1], vcom[1]};
  // the pendulum's pivot is the ground under the stance foot
  const Eigen::Vector3d pivot(stance[0], stance[1], stance[2] - foothold_.footRadius());
  // the next pivot's height: first the smoothed ground under the CoM; then, where the map's
  // ground at that footstep differs (a step up or down), the plan once more with the footstep's
  // own ground (the pendulum after the switch is as long as it will be)
  const int side = c.swing_left ? 1 : -1;
  const double z_guess = terrain_->smoothGround(com[0], com[1]);
  plan_ = planner_.plan(now, pivot, time_to_switch, side, z_guess, p);
  plan_.footstep = foothold_.offEdges(plan_.footstep);
  if (foothold_.replanPivot(plan_.footstep, z_guess)) {
    const int first_iterations = plan_.iterations;
    // the same stance phase to the same switch: the first plan's integration to it is reused
    const SwitchPrediction first_switch = plan_.nominal_switch;
    plan_ = planner_.plan(now, pivot, time_to_switch, side, foothold_.ground(plan_.footstep), p, &first_switch);
    plan_.footstep = foothold_.offEdges(plan_.footstep);
    plan_.iterations += first_iterations;
  }
  // a step down toward the goal: not so close to the ground it steps down from that a short
  // landing meets its corner
  plan_.footstep = foothold_.clearOfDrop(plan_.footstep, c.lift_start.head<2>(), p.goal_x, com[0]);
  target_ = foothold_.landingPoint(plan_.footstep);
  planned_ = true;
  last_plan_ = last_check_ = c.time;
  plan_state_ = now;
  plan_pivot_ = pivot;
  record_.time = c.time;
  record_.footstep = plan_.footstep;
  record_.switch_x = plan_.switch_state.x;
  record_.switch_dx = plan_.switch_state.dx;
  record_.switch_y = plan_.switch_state.y;
  record_.switch_dy = plan_.switch_state.dy;
  record_.iterations = plan_.iterations;
  record_.clamped = plan_.clamped;
  record_.extension = plan_.extension;
  record_.timing_shift = plan_.timing_shift;
  record_.goal_x = p.goal_x;
  landing_end_ = T.landing + early_ + plan_.extension + plan_.timing_shift;
}

}  // namespace wbosc
