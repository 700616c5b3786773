#include "wbosc/planning/phase_space_planner.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace wbosc {

namespace {
PipState coast(PipState s, double t) noexcept {  // no horizontal acceleration for t
  s.x += s.dx * t;
  s.y += s.dy * t;
  return s;
}
}  // namespace

void PiecewiseSurface::evaluate(double x, double, double& h, double& hx, double& hy, double& hxx, double& hxy,
                                double& hyy) const noexcept {
  hy = hxy = hyy = 0.0;
  auto blend = [&](double a, double b, double from, double to) {  // half cosine from `from` to `to`
    const double L = b - a, s = (x - a) / L;
    const double c = std::cos(M_PI * s), sn = std::sin(M_PI * s);
    h = from + (to - from) * 0.5 * (1.0 - c);
    hx = (to - from) * 0.5 * M_PI / L * sn;
    hxx = (to - from) * 0.5 * (M_PI / L) * (M_PI / L) * c;
  };
  if (x <= x0_) { h = h_; hx = hxx = 0.0; }
  else if (x < x1_) blend(x0_, x1_, h_, h_ + d_);
  else if (x <= x2_) { h = h_ + d_; hx = hxx = 0.0; }
  else if (x < x3_) blend(x2_, x3_, h_ + d_, h_);
  else { h = h_; hx = hxx = 0.0; }
}

void PrismaticInvertedPendulum::acceleration(const PipState& s, double xp, double yp, double zp, double& ax,
                                             double& ay) const noexcept {
  double h, hx, hy, hxx, hxy, hyy;
  surface_->evaluate(s.x, s.y, h, hx, hy, hxx, hxy, hyy);
  const double z = std::max(h - zp, 1e-3);
  const double lx = s.x - xp, ly = s.y - yp;
  const double slope = hx * lx + hy * ly;
  const double denominator = 1.0 - slope / z;
  double zdd = (hxx * s.dx * s.dx + 2.0 * hxy * s.dx * s.dy + hyy * s.dy * s.dy + g_ / z * slope);
  zdd = std::abs(denominator) > 1e-6 ? zdd / denominator : 0.0;
  const double k = (g_ + zdd) / z;
  ax = k * lx;
  ay = k * ly;
}

PipState PrismaticInvertedPendulum::integrate(PipState s, double xp, double yp, double zp, double duration,
                                             bool* capped) const noexcept {
  if (!(duration > 0.0)) return s;
  if (!std::isfinite(duration)) {  // no state at an infinite time: the state stays, flagged
    if (capped) *capped = true;
    return s;
  }
  double steps = std::ceil(duration / dt_ - 1e-9);
  if (!(steps <= kMaxIntegrationSteps)) {  // (also a step that is not a number)
    steps = kMaxIntegrationSteps;
    if (capped) *capped = true;
  }
  if (!(steps >= 1.0)) return s;
  const int n = static_cast<int>(steps);
  const double h = duration / n;
  for (int i = 0; i < n; ++i) {
    double a1x, a1y, a2x, a2y, a3x, a3y, a4x, a4y;
    acceleration(s, xp, yp, zp, a1x, a1y);
    PipState s2{s.x + 0.5 * h * s.dx, s.dx + 0.5 * h * a1x, s.y + 0.5 * h * s.dy, s.dy + 0.5 * h * a1y};
    acceleration(s2, xp, yp, zp, a2x, a2y);
    PipState s3{s.x + 0.5 * h * s2.dx, s.dx + 0.5 * h * a2x, s.y + 0.5 * h * s2.dy, s.dy + 0.5 * h * a2y};
    acceleration(s3, xp, yp, zp, a3x, a3y);
    PipState s4{s.x + h * s3.dx, s.dx + h * a3x, s.y + h * s3.dy, s.dy + h * a3y};
    acceleration(s4, xp, yp, zp, a4x, a4y);
    s.x += h / 6.0 * (s.dx + 2 * s2.dx + 2 * s3.dx + s4.dx);
    s.y += h / 6.0 * (s.dy + 2 * s2.dy + 2 * s3.dy + s4.dy);
    s.dx += h / 6.0 * (a1x + 2 * a2x + 2 * a3x + a4x);
    s.dy += h / 6.0 * (a1y + 2 * a2y + 2 * a3y + a4y);
  }
  return s;
}

Eigen::Vector2d PhaseSpacePlanner::reversalVelocity(const PipState& s, const Eigen::Vector2d& foot, double z,
                                                    const PlannerParams& p, Eigen::Vector2d* position,
                                                    bool* capped) const noexcept {
  const double tc = std::clamp(p.dual_time, 0.0, std::min(p.t_prime_x, p.t_prime_y));
  const double t1 = std::min(p.t_prime_x, p.t_prime_y) - tc, t2 = std::max(p.t_prime_x, p.t_prime_y) - tc;
  const PipState a = pip_->integrate(coast(s, tc), foot[0], foot[1], z, t1, capped);
  const PipState b = pip_->integrate(a, foot[0], foot[1], z, t2 - t1, capped);
  const bool x_first = p.t_prime_x <= p.t_prime_y;
  if (position) *position = {x_first ? a.x : b.x, x_first ? b.y : a.y};
  return {x_first ? a.dx : b.dx, x_first ? b.dy : a.dy};
}

void PhaseSpacePlanner::solveAt(const PipState& now, const Eigen::Vector3d& stance, double time_to_switch,
                                int swing_side, double z_next, const PlannerParams& p, PlanResult& out,
                                const SwitchPrediction* known) const noexcept {
  const double g = pip_->gravity();
  bool capped = false;  // an integration reached its cap
  const bool reuse = known && known->valid && known->time_to_switch == time_to_switch && known->stance == stance &&
                     known->now.x == now.x && known->now.dx == now.dx && known->now.y == now.y &&
                     known->now.dy == now.dy;
  const PipState sw =
      reuse ? known->state : pip_->integrate(now, stance[0], stance[1], stance[2], std::max(0.0, time_to_switch), &capped);
  if (reuse) capped = known->capped;
  out.nominal_switch = SwitchPrediction{true, now, stance, time_to_switch, sw, capped};
  out.switch_state = sw;
  out.converged = false;
  out.iterations = 0;
  out.limits = 0;
  // initial guess: the linear pendulum's velocity-reversal step, x_p = x + ẋ coth(ω t′)/ω
  const double z0 = std::max(pip_->surface().height(sw.x, sw.y) - z_next, 0.05);
  const double w = std::sqrt(g / z0);
  const double tc = std::clamp(p.dual_time, 0.0, std::min(p.t_prime_x, p.t_prime_y));
  const double tx = p.t_prime_x - tc, ty = p.t_prime_y - tc;
  const PipState sc = coast(sw, tc);
  Eigen::Vector2d foot(velocityReversalStep(sc.x, sc.dx, w, tx), velocityReversalStep(sc.y, sc.dy, w, ty));
  // Newton with a 2x2 Jacobian (x and y couple through z on curved surfaces): the linear
  // pendulum's, ∂ẋ(t′)/∂x_p = −ω sinh(ω t′) per axis at the local height, to start, improved by
  // Broyden's rank-one update after every step (the map is monotonic and nearly linear; on flat
  // ground the first step is exact). No extra integrations for derivatives.
  Eigen::Vector2d r = reversalVelocity(sw, foot, z_next, p, nullptr, &capped);
  Eigen::Matrix2d J = Eigen::Matrix2d::Zero();
  J(0, 0) = -w * std::sinh(w * tx);
  J(1, 1) = -w * std::sinh(w * ty);
  const int max_iterations = std::min(p.max_iterations, PlanResult::kMaxNewtonIterations);
  for (int it = 0; it < max_iterations; ++it) {
    out.iterations = it + 1;
    if (r.cwiseAbs().maxCoeff() < p.tolerance) { out.converged = true; break; }
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-18)) break;
    const Eigen::Vector2d step = -(J.inverse() * r);
    foot += step;
    const Eigen::Vector2d r_new = reversalVelocity(sw, foot, z_next, p, nullptr, &capped);
    const double ss = step.squaredNorm();
    if (ss > 0.0) J += (r_new - r - J * step) * step.transpose() / ss;
    r = r_new;
  }
  if (!out.converged && r.allFinite() && r.cwiseAbs().maxCoeff() < p.tolerance) out.converged = true;
  if (!out.converged) out.limits |= PlanResult::kNewtonLimit;
  if (capped) out.limits |= PlanResult::kIntegrationLimit;
  if (!out.converged || !foot.allFinite()) {  // fall back to the linear-pendulum step
    foot = Eigen::Vector2d(velocityReversalStep(sc.x, sc.dx, w, tx), velocityReversalStep(sc.y, sc.dy, w, ty));
    if (!foot.allFinite()) foot = Eigen::Vector2d(sw.x, sw.y);
  }
  // goal bias: x_p = x_reversal + κ (x_switch − x_goal)
  foot[0] += std::clamp(p.kappa_x * (sw.x - p.goal_x), -p.max_goal_bias, p.max_goal_bias);
  foot[1] += std::clamp(p.kappa_y * (sw.y - p.goal_y), -p.max_goal_bias, p.max_goal_bias);
  out.footstep = reachableStep(foot, Eigen::Vector2d(sw.x, sw.y), stance.head<2>(), swing_side, p, out.reach_violation);
  out.clamped = out.reach_violation > 1e-12;
}

Eigen::Vector2d reachableStep(Eigen::Vector2d foot, const Eigen::Vector2d& com, const Eigen::Vector2d& stance,
                              int swing_side, const PlannerParams& p, double& violation) noexcept {
  const Eigen::Vector2d raw = foot;
  foot[0] = std::clamp(foot[0], com[0] - p.max_step_x, com[0] + p.max_step_x);
  const double lateral = std::clamp(swing_side * (foot[1] - com[1]), p.min_step_y, p.max_step_y);
  foot[1] = com[1] + swing_side * lateral;
  const double separation = std::clamp(swing_side * (foot[1] - stance[1]), p.min_foot_separation, p.max_foot_separation);
  foot[1] = stance[1] + swing_side * separation;
  // and forward or back at most the feet's distance from the stance foot: the bounds above follow
  // the switch state, which diverges (10^7 m in 0.3 s) once the CoM falls toward the stance foot's
  // height; only such states meet this bound
  foot[0] = std::clamp(foot[0], stance[0] - p.max_foot_separation, stance[0] + p.max_foot_separation);
  violation = (foot - raw).norm();
  if (!std::isfinite(violation)) violation = 1e9;
  return foot;
}

PlanResult PhaseSpacePlanner::plan(const PipState& now, const Eigen::Vector3d& stance, double time_to_switch,
                                   int swing_side, double z_next, const PlannerParams& p,
                                   const SwitchPrediction* known) const noexcept {
  PlanResult out;
  const double tc = std::clamp(p.dual_time, 0.0, std::min(p.t_prime_x, p.t_prime_y));
  double t_switch = std::max(0.0, time_to_switch);
  solveAt(now, stance, t_switch, swing_side, z_next, p, out, known);
  const SwitchPrediction nominal = out.nominal_switch;  // (later solves at other times overwrite it)
  unsigned limits = out.limits;  // the caps any solve of this plan reached
  if (p.adapt_timing && out.clamped) {
    // the window of switch times, and the one closest to nominal whose step is reachable
    const double lo = std::min(t_switch, std::max(0.0, p.min_time_to_switch));
    const double hi = t_switch + std::max(0.0, p.max_timing_delay);
    const int n = std::clamp(p.timing_samples, 2, 64);
    double best_t = t_switch, best_v = out.reach_violation, best_fit = -1.0;
    for (int i = 0; i < n; ++i) {
      const double t = lo + (hi - lo) * i / (n - 1);
      PlanResult trial;
      solveAt(now, stance, t, swing_side, z_next, p, trial);
      limits |= trial.limits;
      if (!trial.clamped) {
        if (best_fit < 0.0 || std::abs(t - t_switch) < std::abs(best_fit - t_switch)) best_fit = t;
      } else if (trial.reach_violation < best_v) {
        best_v = trial.reach_violation;
        best_t = t;
      }
    }
    if (best_fit >= 0.0) {
      // bisection between the reachable sample and the nominal side: the reachable switch time
      // closest to the nominal one (the least change of the gait)
      double good = best_fit, bad = (best_fit < t_switch) ? std::min(t_switch, best_fit + (hi - lo) / (n - 1))
                                                        : std::max(t_switch, best_fit - (hi - lo) / (n - 1));
      if (p.timing_iterations > PlanResult::kMaxTimingIterations) limits |= PlanResult::kTimingLimit;
      const int timing_iterations = std::min(p.timing_iterations, PlanResult::kMaxTimingIterations);
      for (int it = 0; it < timing_iterations; ++it) {
        const double mid = 0.5 * (good + bad);
        PlanResult trial;
        solveAt(now, stance, mid, swing_side, z_next, p, trial);
        limits |= trial.limits;
        (trial.clamped ? bad : good) = mid;
      }
      best_t = good;
    }
    if (best_t != t_switch) {
      t_switch = best_t;
      solveAt(now, stance, t_switch, swing_side, z_next, p, out);
      limits |= out.limits;
      out.timing_shift = t_switch - std::max(0.0, time_to_switch);
    }
  }
  // the hybrid rule: extend the swing while the velocity at the following switch would be too small
  if (p.min_switch_velocity > 0.0) {
    // extensions of extension_step up to max_extension, at most kMaxExtensionSteps of them (none
    // with a step that is not positive); flagged when the last one is still too slow
    const bool can_extend = p.extension_step > 0.0;
    int extensions = 0;
    for (double extension = 0.0;; extension += p.extension_step, ++extensions) {
      if (extension > 0.0) {
        solveAt(now, stance, t_switch + extension, swing_side, z_next, p, out);
        limits |= out.limits;
      }
      out.extension = extension;
      bool capped = false;
      const PipState next = pip_->integrate(coast(out.switch_state, tc), out.footstep[0], out.footstep[1], z_next,
                                            std::max(0.0, p.step_period - tc), &capped);
      if (capped) limits |= PlanResult::kIntegrationLimit;
      out.next_switch_velocity = {next.dx, next.dy};
      const bool too_slow = out.next_switch_velocity.norm() < p.min_switch_velocity;
      if (!too_slow) break;
      if (!can_extend || extensions >= PlanResult::kMaxExtensionSteps ||
          extension + p.extension_step > p.max_extension + 1e-12) {
        limits |= PlanResult::kExtensionLimit;
        break;
      }
    }
  }
  out.limits = limits;
  out.nominal_switch = nominal;
  // where the velocity reverses (with the final step)
  if (p.want_path) {
    Eigen::Vector2d pos;
    reversalVelocity(out.switch_state, out.footstep, z_next, p, &pos);
    out.velocity_reversal = pos;
  }
  if (!p.want_path) return out;
  // predicted path: before the switch (stance foot) and after it (the planned foot)
  const int half = PlanResult::kPath / 2;
  PipState s = now;
  const double t_sw = std::max(0.0, time_to_switch + out.timing_shift + out.extension);
  for (int i = 0; i < half; ++i) {
    const double t = t_sw * i / (half - 1);
    if (i > 0) s = pip_->integrate(s, stance[0], stance[1], stance[2], t_sw / (half - 1));
    out.path[i] = Eigen::Vector4d(t, s.x, s.y, 0.0);
  }
  s = out.switch_state;
  const double t_after = std::max(p.t_prime_x, p.t_prime_y);
  for (int i = 0; i < half; ++i) {
    if (i > 0) {  // the coast through double support first, then the pendulum on the new foot
      const double t0 = t_after * (i - 1) / (half - 1), t1 = t_after * i / (half - 1);
      const double c = std::clamp(tc - t0, 0.0, t1 - t0);
      s = pip_->integrate(coast(s, c), out.footstep[0], out.footstep[1], z_next, t1 - t0 - c);
    }
    out.path[half + i] = Eigen::Vector4d(t_sw + t_after * i / (half - 1), s.x, s.y, 1.0);
  }
  out.path_size = PlanResult::kPath;
  return out;
}

StepToStep stepToStepMatrix(double h, double T, double t_prime, double kappa, double g, double dual_time) {
  // With the double-support coast (PlannerParams::dual_time = t_c): after the switch the CoM moves
  // at constant velocity for t_c, x_c = x + ẋ t_c; the footstep is x_p = x_c + ẋ coth(ω (t′ − t_c))/ω
  // + κ x; then the pendulum on x_p runs for T − t_c. With C, S of ω (T − t_c):
  //   x⁺ = (1 + κ − κ C) x + (t_c + (S + (1 − C) coth)/ω) ẋ,   ẋ⁺ = −κ ω S x + (C − S coth) ẋ
  // (t_c = 0: eqs. 20-26 with the sign of κ that gives Table II).
  const double tc = std::clamp(dual_time, 0.0, std::min(t_prime, T));
  const double w = std::sqrt(g / h), C = std::cosh(w * (T - tc)), S = std::sinh(w * (T - tc));
  const double coth = 1.0 / std::tanh(w * (t_prime - tc));
  StepToStep out;
  out.A_prime << 1.0 + kappa - kappa * C, tc + (S + (1.0 - C) * coth) / w, -kappa * w * S, C - S * coth;
  Eigen::EigenSolver<Eigen::Matrix2d> es(out.A_prime);
  out.eigenvalues = es.eigenvalues();
  return out;
}

}  // namespace wbosc
