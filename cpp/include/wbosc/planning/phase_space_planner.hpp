// The prismatic inverted pendulum (PIP, paper Appendix B), height surfaces z = h(x, y), the
// phase-space "constant time to velocity reversal" foot placement planner (Sec. V) and its
// linear stability analysis (Sec. V-B, eqs. 12-26). Eigen only; real-time safe (bounded work,
// no allocation) so the planner can run inside the servo tick.
//
// PIP (eqs. 45-51): with the stance foot at p = (x_p, y_p, z_p) and the CoM on the surface,
//   z = h(x, y) − z_p,   ẍ = (g + z̈)/z (x − x_p),   ÿ = (g + z̈)/z (y − y_p),
//   z̈ = [h_xx ẋ² + 2 h_xy ẋ ẏ + h_yy ẏ² + (g/z)(h_x (x − x_p) + h_y (y − y_p))]
//        / [1 − (h_x (x − x_p) + h_y (y − y_p))/z].
// Corrections (docs/equations.md): eq. 50 prints g/z in the denominator (dimensionally a 1/s²
// where 1/m is needed; eq. 51 has it right); eq. 48 omits the mixed term 2 h_xy ẋ ẏ (zero on the
// paper's surfaces, which vary along x only); eq. 49 says "plugging (44) into (47)" for (45) into (48).
// Integration: classical RK4 with a fixed step (default 4 ms, ω·dt ≈ 0.013; the footstep agrees
// with the analytic linear pendulum to 1e-6 m, tested).
//
// Bounded work (the worst tick, docs/benchmarks.md): every loop has a hard cap with a defined
// result when it is reached, flagged in PlanResult::limits. An integration takes at most
// kMaxIntegrationSteps RK4 steps (a longer one takes longer steps; a duration that is not finite
// leaves the state where it is); Newton at most min(max_iterations, kMaxNewtonIterations) steps,
// and without convergence the footstep is the linear pendulum's; the timing bisection at most
// kMaxTimingIterations halvings; the hybrid rule at most kMaxExtensionSteps extensions (none with
// an extension_step that is not positive).
//
// Planner: from the current CoM state, integrate to the nominal switch; then Newton's method with
// numerical derivatives finds the next footstep such that the CoM velocity is zero t′ after the
// switch (x and y with their own t′); the goal bias adds κ (x_switch − x_goal) (the sign that gives
// Table II's eigenvalues; eq. 19 prints the opposite); the step is clamped to the reachable box;
// the hybrid rule extends the swing when the velocity at the following switch would be too small.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <memory>

namespace wbosc {

// ---------------------------------------------------------------- height surfaces
class HeightSurface {
 public:
  virtual ~HeightSurface() = default;
  // h, and its first and second partial derivatives at (x, y)
  virtual void evaluate(double x, double y, double& h, double& hx, double& hy, double& hxx, double& hxy,
                        double& hyy) const noexcept = 0;
  double height(double x, double y) const noexcept {
    double h, a, b, c, d, e;
    evaluate(x, y, h, a, b, c, d, e);
    return h;
  }
};

class FlatSurface : public HeightSurface {
 public:
  explicit FlatSurface(double h) : h_(h) {}
  void evaluate(double, double, double& h, double& hx, double& hy, double& hxx, double& hxy, double& hyy) const noexcept override {
    h = h_; hx = hy = hxx = hxy = hyy = 0.0;
  }
 private:
  double h_;
};

class SlopedSurface : public HeightSurface {
 public:
  SlopedSurface(double h0, double gx, double gy) : h0_(h0), gx_(gx), gy_(gy) {}
  void evaluate(double x, double y, double& h, double& hx, double& hy, double& hxx, double& hxy, double& hyy) const noexcept override {
    h = h0_ + gx_ * x + gy_ * y; hx = gx_; hy = gy_; hxx = hxy = hyy = 0.0;
  }
 private:
  double h0_, gx_, gy_;
};

// The paper's rough-terrain surface (Sec. V-A): three constant pieces along x joined by two
// half-cosine segments (first-order continuous): h_low for x < x0, rising to h_low + rise over
// [x0, x1], constant until x2, falling back over [x2, x3].
class PiecewiseSurface : public HeightSurface {
 public:
  PiecewiseSurface(double h_low, double rise, double x0, double x1, double x2, double x3)
      : h_(h_low), d_(rise), x0_(x0), x1_(x1), x2_(x2), x3_(x3) {}
  void evaluate(double x, double, double& h, double& hx, double& hy, double& hxx, double& hxy, double& hyy) const noexcept override;
 private:
  double h_, d_, x0_, x1_, x2_, x3_;
};

// ---------------------------------------------------------------- the pendulum
struct PipState {
  double x = 0, dx = 0, y = 0, dy = 0;
};

class PrismaticInvertedPendulum {
 public:
  // at most this many RK4 steps per integrate() (16 s at the default 4 ms)
  static constexpr int kMaxIntegrationSteps = 4096;
  explicit PrismaticInvertedPendulum(const HeightSurface& surface, double step = 4e-3, double gravity = 9.81)
      : surface_(&surface), dt_(step), g_(gravity) {}
  // Accelerations (ẍ, ÿ) at a state with the stance foot at (xp, yp, zp).
  void acceleration(const PipState& s, double xp, double yp, double zp, double& ax, double& ay) const noexcept;
  // Integrate for `duration` s: ceil(duration / step) equal RK4 steps of at most `step`, but at
  // most kMaxIntegrationSteps (then longer ones); a duration that is not finite returns `s`.
  // *capped (if given) is set true when either limit applied, and left alone otherwise.
  PipState integrate(PipState s, double xp, double yp, double zp, double duration, bool* capped = nullptr) const noexcept;
  double step() const { return dt_; }
  double gravity() const { return g_; }
  const HeightSurface& surface() const { return *surface_; }

 private:
  const HeightSurface* surface_;
  double dt_, g_;
};

// The linear inverted pendulum (a flat CoM surface, ω = √(g/h)) in closed form: the planner's
// initial guess and the step strategies' quick look-ahead use these, and the RK4 PIP above
// agrees with them on a flat surface (test_planner.py).
// State (p, ṗ) in the plane advanced by dt s about the pivot: p − p_f = d cosh(ωt) + ḋ sinh(ωt)/ω.
inline void linearPendulumFlow(Eigen::Vector2d& p, Eigen::Vector2d& dp, const Eigen::Vector2d& pivot, double omega,
                               double dt) noexcept {
  const double ch = std::cosh(omega * dt), sh = std::sinh(omega * dt);
  const Eigen::Vector2d d = p - pivot;
  p = pivot + d * ch + dp / omega * sh;
  dp = d * omega * sh + dp * ch;
}
// The footstep at which the velocity reverses t′ s after the switch: x + ẋ coth(ω t′)/ω (m).
inline double velocityReversalStep(double x, double dx, double omega, double t_prime) noexcept {
  return x + dx / (omega * std::tanh(omega * t_prime));
}

// ---------------------------------------------------------------- the planner
struct PlannerParams {
  double t_prime_x = 0.185, t_prime_y = 0.18;  // Table II
  double kappa_x = 0.4, kappa_y = 0.4;         // Table II (sign: see the header comment)
  double goal_x = 0.0, goal_y = 0.0;
  double max_goal_bias = 0.05;                 // m: |κ (x_switch − x_goal)| per axis is capped (a far goal
                                               // pulls with bounded steps instead of one huge one)
  double step_period = 0.335;                  // nominal switch-to-switch time (for the hybrid rule)
  // reachable steps, relative to the CoM at the switch: x in [−max_step_x, max_step_x];
  // y measured outward on the swing leg's side in [min_step_y, max_step_y]
  double max_step_x = 0.35, min_step_y = 0.05, max_step_y = 0.40;
  // and relative to the stance foot, on the swing leg's side: no crossing, no collision; at most
  // the feet's distance with both legs abducted 0.3 rad outward (robots/hume.toml); forward and
  // back also at most max_foot_separation from the stance foot
  double min_foot_separation = 0.06, max_foot_separation = 0.8;
  double min_switch_velocity = 0.0;            // hybrid rule: extend the swing if |v_next| below (m/s)
  double max_extension = 0.1, extension_step = 0.01;  // s
  int max_iterations = 20;
  // m/s: |ẋ(t′)| below it; about 5e-7 m of footstep, 300x below the RK4 discretisation error on
  // the curved surface (~1.5e-4 m at 4 ms against 1 ms), so tighter buys nothing
  double tolerance = 1e-6;
  bool want_path = false;                      // also sample the predicted CoM path (for plots)
  // s after the switch during which the CoM coasts (no horizontal acceleration) before the new
  // foot becomes the pendulum's pivot: the double-support phases (landing transition, dual
  // support, lifting transition), in which the dual-support controller leaves the CoM's
  // horizontal motion free. t′ and the step period still count from the switch (0: off).
  double dual_time = 0.0;
  // Adaptive step timing (beyond the paper, after Khadiv et al. 2016): when the velocity-reversal
  // step for the nominal switch time is out of reach (clamped), the planner moves the switch to
  // the time closest to the nominal one, within [min_time_to_switch from now, nominal +
  // max_timing_delay], at which the step is reachable (bisection on the reach violation; the
  // least violation where none is reachable). Off: Table II's fixed timing.
  bool adapt_timing = false;
  double min_time_to_switch = 0.05;            // s from now: the swing leg cannot land sooner
  double max_timing_delay = 0.0;               // s: the latest switch after the nominal one
  int timing_samples = 8;                      // switch times sampled over the window (then bisection)
  int timing_iterations = 12;                  // bisection steps toward the reachability boundary
};

// The first integration of a plan: the state `time_to_switch` from `now` over a stance pivot.
// It does not depend on the next pivot's height, so a second plan of the same stance phase with
// another z_next (the walking behaviour's re-plan with the footstep's own ground) can take the
// first plan's instead of integrating again: the same result, bit for bit. The planner uses it
// only when now, stance and time_to_switch are exactly those it was integrated for (the caller
// keeps the pendulum's surface the same between the two plans).
struct SwitchPrediction {
  bool valid = false;
  PipState now;
  Eigen::Vector3d stance = Eigen::Vector3d::Zero();
  double time_to_switch = 0.0;
  PipState state;       // at the switch
  bool capped = false;  // the integration reached its step cap
};

struct PlanResult {
  // bits of `limits`: the iteration caps this plan reached (see the header comment)
  static constexpr unsigned kNewtonLimit = 1u;       // Newton did not converge (cap or singular Jacobian): the
                                                     // linear pendulum's footstep is used
  static constexpr unsigned kIntegrationLimit = 2u;  // an integration hit kMaxIntegrationSteps or a non-finite duration
  static constexpr unsigned kTimingLimit = 4u;       // timing_iterations above kMaxTimingIterations was cut to it
  static constexpr unsigned kExtensionLimit = 8u;    // the hybrid rule stopped at its cap still too slow
  static constexpr int kMaxNewtonIterations = 100;
  static constexpr int kMaxTimingIterations = 60;    // 2^-60 of the sample spacing: past double precision
  static constexpr int kMaxExtensionSteps = 100;
  bool converged = false;
  int iterations = 0;
  unsigned limits = 0;
  bool clamped = false;
  double extension = 0.0;                      // s added to the swing by the hybrid rule
  double timing_shift = 0.0;                   // s the switch moved by adaptive timing (< 0: earlier)
  double reach_violation = 0.0;                // m the velocity-reversal step lay beyond reach (0: reachable)
  PipState switch_state;                       // predicted state at the switch (♢ of Fig. 4)
  SwitchPrediction nominal_switch;             // the integration to the nominal switch (for a re-plan)
  Eigen::Vector2d footstep = Eigen::Vector2d::Zero();
  Eigen::Vector2d velocity_reversal = Eigen::Vector2d::Zero();  // predicted (x, y) when ẋ, ẏ = 0 (with want_path)
  Eigen::Vector2d next_switch_velocity = Eigen::Vector2d::Zero();  // computed when the hybrid rule is on
  static constexpr int kPath = 64;
  int path_size = 0;                           // predicted CoM path before and after the switch
  std::array<Eigen::Vector4d, kPath> path{};   // (t, x, y, phase: 0 before the switch, 1 after)
};

class PhaseSpacePlanner {
 public:
  explicit PhaseSpacePlanner(const PrismaticInvertedPendulum& pip) : pip_(&pip) {}
  // now: CoM state; stance foot (x, y, z); time to the nominal switch; swing_side +1 if the
  // swing foot is on the left (y > stance), −1 if on the right; next foot height z_next.
  // known: a previous plan's nominal_switch (used only if it is for this now, stance and time).
  PlanResult plan(const PipState& now, const Eigen::Vector3d& stance, double time_to_switch, int swing_side,
                  double z_next, const PlannerParams& p, const SwitchPrediction* known = nullptr) const noexcept;

 private:
  // the step for a switch `time_to_switch` from now (Newton, goal bias, reach clamp), without the
  // hybrid rule, timing adaptation or path
  void solveAt(const PipState& now, const Eigen::Vector3d& stance, double time_to_switch, int swing_side,
               double z_next, const PlannerParams& p, PlanResult& out,
               const SwitchPrediction* known = nullptr) const noexcept;
  // velocities (ẋ at t′x, ẏ at t′y) after the switch for a footstep; also the positions there
  Eigen::Vector2d reversalVelocity(const PipState& s, const Eigen::Vector2d& foot, double z, const PlannerParams& p,
                                   Eigen::Vector2d* position = nullptr, bool* capped = nullptr) const noexcept;
  const PrismaticInvertedPendulum* pip_;
};

// The closest reachable footstep to `foot` (m, world x, y): along x within ±max_step_x of the CoM
// at the switch `com`; along y outward on the swing side (±1) in [min_step_y, max_step_y] of it;
// then, on the swing side of the stance foot, in [min_foot_separation, max_foot_separation] of it
// (no crossing; this bound wins where the two disagree), and along x within max_foot_separation of
// it. violation: the distance moved (m; 1e9 where not finite).
Eigen::Vector2d reachableStep(Eigen::Vector2d foot, const Eigen::Vector2d& com, const Eigen::Vector2d& stance,
                              int swing_side, const PlannerParams& p, double& violation) noexcept;

// ---------------------------------------------------------------- stability (eqs. 12-26)
struct StepToStep {
  Eigen::Matrix2d A_prime;  // closed-loop step-to-step matrix
  Eigen::Vector2cd eigenvalues;
};
// Linear inverted pendulum of height h, step period T, law x_p = x + ẋ coth(ω t′)/ω + κ (x − x_d);
// with dual_time t_c > 0 the planner's double-support coast (the CoM at constant velocity for t_c
// after the switch, then the pendulum on the new foot; t′ and T count from the switch).
StepToStep stepToStepMatrix(double height, double period, double t_prime, double kappa, double gravity = 9.81,
                            double dual_time = 0.0);

}  // namespace wbosc
