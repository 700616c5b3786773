#include "wbosc/locomotion/dcm_stepper.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>

#include "wbosc/planning/phase_space_planner.hpp"
#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

DcmStepper::DcmStepper(const WalkingTiming& timing, const ReplanOptions& replanning, const FootChoiceOptions& foot_choice,
                       const StepPlanningOptions& planner, const DcmOptions& dcm, double foot_radius, const Terrain& terrain)
    : PlannedStepper(timing, replanning, foot_choice, terrain, foot_radius, planner.pivot_at_footstep),
      planning_(planner),
      dcm_(dcm) {}

double DcmStepper::omegaAt(const StepContext& c, const Eigen::Vector3d& foot) const noexcept {
  return pendulumOmega(c, foot, foothold_.footRadius(), gravity_, choice_.min_pendulum_height);
}

Eigen::Vector2d DcmStepper::nominalOffset(double omega, double step_x, double drift_y, int pivot_side) const noexcept {
  // one step on the periodic gait, in the new pivot's frame: the pendulum for the swing (lifting
  // and landing), then the coast: s' = C M s, C = [1 t_c; 0 1], M the pendulum's flow. Steps of L:
  // s = C M s − (L, 0), so (I − C M) s = −(L, 0); alternating sides, the next pivot −side·W away
  // and the state mirrored: −s = C M s − (D, 0), so (I + C M) s = (D, 0). The DCM offset is
  // s_x + s_v/ω. (Without the coast: L/(e^{ωT} − 1) and D/(1 + e^{ωT}).)
  const double T = timing_.lifting + timing_.landing, tc = std::max(0.0, planning_.params.dual_time);
  const double ch = std::cosh(omega * T), sh = std::sinh(omega * T);
  Eigen::Matrix2d M, C;
  M << ch, sh / omega, omega * sh, ch;
  C << 1.0, tc, 0.0, 1.0;
  const Eigen::Matrix2d CM = C * M, I = Eigen::Matrix2d::Identity();
  const auto offset = [omega](const Eigen::Matrix2d& A, const Eigen::Vector2d& rhs) {
    const double det = A.determinant();
    if (!(std::abs(det) > 1e-12)) return 0.0;
    const Eigen::Vector2d s = A.inverse() * rhs;
    return s[0] + s[1] / omega;
  };
  const double alternating = offset(I + CM, Eigen::Vector2d(-pivot_side * dcm_.step_width, 0.0));
  return {offset(I - CM, Eigen::Vector2d(-step_x, 0.0)), alternating + offset(I - CM, Eigen::Vector2d(-drift_y, 0.0))};
}

DcmStepper::Solution DcmStepper::evaluate(const StepContext& c, const Eigen::Vector3d& stance, int swing_side,
                                          double omega, double t, double t_nom) const noexcept {
  Solution s;
  s.time_to_switch = t;
  s.evaluations = 1;
  // the CoM at the switch (the pendulum on the stance foot), then the coast; ξ when the new foot
  // becomes the pivot
  Eigen::Vector2d p = c.com.head<2>(), v = c.com_velocity.head<2>();
  linearPendulumFlow(p, v, stance.head<2>(), omega, t);
  s.com_switch = p;
  s.velocity_switch = v;
  const double tc = std::max(0.0, planning_.params.dual_time);
  s.dcm = p + v * tc + v / omega;
  // the nominal step toward the goal (at the time of this plan)
  const double elapsed = std::max(0.0, c.time - timing_.release_time);
  s.goal_x = goalX(planning_, elapsed);
  const double period = timing_.lifting + timing_.landing + tc;
  const double bound = dcm_.max_goal_step;
  const double step_x = goalSpeed(planning_, elapsed) * period +
                        std::clamp(dcm_.goal_gain * (s.goal_x - s.dcm[0]), -bound, bound);
  // laterally the DCM sways from foot to foot: the goal error is the gait's centre line's, midway
  // between the stance foot and the nominal footstep
  const double centre_y = stance[1] + 0.5 * swing_side * dcm_.step_width;
  const double drift_y = std::clamp(dcm_.goal_gain * (planning_.params.goal_y - centre_y), -bound, bound);
  const Eigen::Vector2d b = nominalOffset(omega, step_x, drift_y, swing_side);
  const Eigen::Vector2d u_nom = stance.head<2>() + Eigen::Vector2d(step_x, swing_side * dcm_.step_width + drift_y);
  // per axis: argmin a_b (ξ − u − b)² + a_u (u − u_nom)², then the reach box (exact per axis: a
  // separable convex cost on a box)
  const double ab = std::max(0.0, dcm_.offset_weight), au = std::max(0.0, dcm_.step_weight);
  const Eigen::Vector2d u_free = ab + au > 0.0 ? Eigen::Vector2d((ab * (s.dcm - b) + au * u_nom) / (ab + au)) : Eigen::Vector2d(s.dcm - b);
  double violation = 0.0;
  s.footstep = reachableStep(u_free, p, stance.head<2>(), swing_side, planning_.params, violation);
  s.clamped = violation > 1e-12;
  const Eigen::Vector2d e = s.dcm - s.footstep - b;
  s.offset_error = e.norm();
  const double dt = t - t_nom;
  s.cost = ab * e.squaredNorm() + au * (s.footstep - u_nom).squaredNorm() +
           (dcm_.timing_weight > 0.0 ? dcm_.timing_weight * dt * dt : 0.0);
  if (!std::isfinite(s.cost) || !s.footstep.allFinite()) {
    s.cost = std::numeric_limits<double>::infinity();
    s.footstep = stance.head<2>() + Eigen::Vector2d(0.0, swing_side * std::max(dcm_.step_width, planning_.params.min_foot_separation));
    s.clamped = true;
  }
  return s;
}

DcmStepper::Solution DcmStepper::solve(const StepContext& c, const Eigen::Vector3d& stance, int swing_side, double t_min,
                                       double t_nom, double t_max) const noexcept {
  const double omega = omegaAt(c, stance);
  t_max = std::max(t_max, t_min);
  t_nom = std::clamp(t_nom, t_min, t_max);
  Solution best = evaluate(c, stance, swing_side, omega, t_nom, t_nom);
  int evaluations = 1;
  const auto keep = [&](const Solution& s) {
    ++evaluations;
    if (s.cost < best.cost) best = s;
    return s.cost;
  };
  if (dcm_.timing_weight >= 0.0 && t_max - t_min > 1e-9) {
    // samples over the window, then golden section between the best sample's neighbours
    const int n = std::clamp(dcm_.timing_samples, 2, 64);
    const double h = (t_max - t_min) / (n - 1);
    int best_i = -1;
    double best_sample = std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) {
      const double cost = keep(evaluate(c, stance, swing_side, omega, t_min + i * h, t_nom));
      if (cost < best_sample) best_sample = cost, best_i = i;
    }
    if (best_i >= 0) {
      constexpr double kGolden = 0.6180339887498949;
      double a = t_min + std::max(0, best_i - 1) * h, z = t_min + std::min(n - 1, best_i + 1) * h;
      double x1 = z - kGolden * (z - a), x2 = a + kGolden * (z - a);
      double f1 = keep(evaluate(c, stance, swing_side, omega, x1, t_nom));
      double f2 = keep(evaluate(c, stance, swing_side, omega, x2, t_nom));
      for (int k = 0; k < std::clamp(dcm_.timing_refinements, 0, 64); ++k) {
        if (f1 < f2) {
          z = x2, x2 = x1, f2 = f1;
          x1 = z - kGolden * (z - a);
          f1 = keep(evaluate(c, stance, swing_side, omega, x1, t_nom));
        } else {
          a = x1, x1 = x2, f1 = f2;
          x2 = a + kGolden * (z - a);
          f2 = keep(evaluate(c, stance, swing_side, omega, x2, t_nom));
        }
      }
    }
  }
  best.evaluations = evaluations;
  return best;
}

void DcmStepper::plan(const StepContext& c) noexcept {
  const WalkingTiming& T = timing_;
  const bool landing = c.phase == WalkPhase::kLanding;
  // the switch: the landing ends landing_end s after the landing phase begins, within the
  // window, and no sooner than min_time_to_switch from now
  const double min_rest = planning_.params.min_time_to_switch;
  double t_min, t_nom, t_max, offset;  // offset: time to switch = landing_end − offset
  if (landing) {
    // a re-plan may move the landing's end sooner (to min_time_to_switch from now at the soonest)
    // or later (to max_landing), but the soonest end never recedes past the one in force: else a
    // re-plan that wants the foot down at once would push its end on each time
    offset = c.phase_time;
    t_nom = T.landing + early_;
    t_min = std::max(offset, std::min(std::max(dcm_.min_landing, offset + min_rest), landing_end_));
    t_max = std::max(dcm_.max_landing + early_, t_min);
  } else {
    offset = -std::max(0.0, T.lifting - c.phase_time);
    t_nom = T.landing;
    t_min = std::max(dcm_.min_landing, min_rest + offset);
    t_max = std::max(dcm_.max_landing, t_min);
  }
  const int side = c.swing_left ? 1 : -1;
  const Solution s = solve(c, c.stance_foot, side, t_min - offset, t_nom - offset, t_max - offset);
  Eigen::Vector2d footstep = foothold_.offEdges(s.footstep);
  footstep = foothold_.clearOfDrop(footstep, c.lift_start.head<2>(), s.goal_x, c.com[0]);
  target_ = foothold_.landingPoint(footstep);
  landing_end_ = s.time_to_switch + offset;
  planned_ = true;
  last_check_ = c.time;
  record_.time = c.time;
  record_.footstep = footstep;
  record_.switch_x = s.com_switch[0];
  record_.switch_dx = s.velocity_switch[0];
  record_.switch_y = s.com_switch[1];
  record_.switch_dy = s.velocity_switch[1];
  record_.iterations = s.evaluations;
  record_.clamped = s.clamped;
  record_.extension = 0.0;
  record_.timing_shift = landing_end_ - t_nom;
  record_.goal_x = s.goal_x;
}

bool DcmStepper::restep(const StepContext& c) const noexcept {
  return captureOutsideLandedFoot(c, choice_.restep_margin, choice_.restep_consistency, foothold_.footRadius(), gravity_,
                                  choice_.min_pendulum_height);
}

StepContext DcmStepper::after(const StepContext& c, const Eigen::Vector3d& pivot, const Eigen::Vector3d& landed,
                              double duration) const noexcept {
  StepContext n = c;
  Eigen::Vector2d p = c.com.head<2>(), v = c.com_velocity.head<2>();
  linearPendulumFlow(p, v, pivot.head<2>(), omegaAt(c, pivot), duration);
  const double tc = std::max(0.0, planning_.params.dual_time);
  n.com.head<2>() = p + v * tc;
  n.com_velocity.head<2>() = v;
  n.time = c.time + duration + tc;
  n.stance_foot = landed;
  n.swing_foot = n.lift_start = pivot;
  n.swing_left = !c.swing_left;
  return n;
}

DcmStepper::Solution DcmStepper::stepAfter(const StepContext& c, const Eigen::Vector3d& stance, int swing_side,
                                           double before) const noexcept {
  const WalkingTiming& T = timing_;
  return solve(c, stance, swing_side, before + T.lifting + dcm_.min_landing, before + T.lifting + T.landing,
               before + T.lifting + dcm_.max_landing);
}

bool DcmStepper::outwardOfStance(const StepContext& c) const noexcept {
  if (choice_.abort_margin < 0.0 || odometryDisagrees(c, choice_.restep_consistency)) return false;
  double omega;
  const double side = c.swing_left ? -1.0 : 1.0;  // outward of the stance foot
  return lateralCaptureOutward(c, c.stance_foot, side, foothold_.footRadius(), gravity_, choice_.min_pendulum_height,
                               omega) > choice_.abort_margin;
}

bool DcmStepper::abortStep(const StepContext& c) const noexcept {
  if (!outwardOfStance(c)) return false;
  // both ways on to the stance foot's own step: this foot lands where the law puts it (beside the
  // stance foot, the reach box's inner bound) at its switch, or back at its lift-off point after
  // abort_landing; the stance foot's step then has the smaller cost
  const int side = c.swing_left ? 1 : -1;
  const Solution on = stepAfter(c, c.stance_foot, side, std::max(0.0, timing_.lifting - c.phase_time) - timing_.lifting);
  const Eigen::Vector3d landed(on.footstep[0], on.footstep[1], c.lift_start[2]);
  const auto stanceStep = [&](const StepContext& n) { return stepAfter(n, n.stance_foot, -side, 0.0).cost; };
  return stanceStep(after(c, c.stance_foot, c.lift_start, choice_.abort_landing)) <
         stanceStep(after(c, c.stance_foot, landed, on.time_to_switch));
}

bool DcmStepper::swapFeet(const StepContext& c) const noexcept {
  if (!outwardOfStance(c)) return false;
  // both ways to the switch: this foot lifts after the rest of the transition, or the other after a
  // whole one; the other foot lifts where its step meets the DCM offset at the smaller cost
  const WalkingTiming& T = timing_;
  const int side = c.swing_left ? 1 : -1;
  return stepAfter(c, c.swing_foot, -side, T.transition).cost <
         stepAfter(c, c.stance_foot, side, std::max(0.0, T.transition - c.phase_time)).cost;
}

bool DcmStepper::replanInLanding(const StepContext& c) noexcept {
  if (replan_.replan_period <= 0.0 || c.swing_contact || c.time - last_check_ < replan_.replan_period ||
      c.phase_time > landing_end_ - replan_.replan_until || c.velocity_faulted ||
      odometryDisagrees(c, replan_.replan_consistency))
    return false;
  // solved again from the state now; a new landing segment only where the answer moved
  const Eigen::Vector3d target = target_;
  const double landing_end = landing_end_;
  const StepPlanRecord record = record_;
  plan(c);
  if ((target_ - target).head<2>().norm() > dcm_.retarget_step || std::abs(landing_end_ - landing_end) > dcm_.retarget_time)
    return true;
  target_ = target;
  landing_end_ = landing_end;
  record_ = record;
  return false;
}

}  // namespace wbosc
