#include "wbosc/locomotion/walking_behavior.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace wbosc {

namespace {

const char* kNames[WalkingBehavior::kTelemetry] = {
    "phase", "swing_left", "steps", "est_com_x", "est_com_y", "est_com_z", "est_com_vx", "est_com_vy", "est_com_vz",
    "plan_foot_x", "plan_foot_y", "plan_switch_x", "plan_switch_dx", "plan_switch_y", "plan_switch_dy",
    "plan_time", "plan_iterations", "plan_clamped", "plan_extension", "swing_target_x", "swing_target_y",
    "swing_target_z", "swing_des_x", "swing_des_y", "swing_des_z", "est_quat_x", "est_quat_y", "est_quat_z",
    "est_quat_w", "status", "transition_weight", "com_height_des", "goal_x", "touchdown_time", "released",
    "estimator_status", "swing_x", "swing_y", "swing_z", "controller_rank_deficit",
    "gyro_only_quat_x", "gyro_only_quat_y", "gyro_only_quat_z", "gyro_only_quat_w",
    "mocap_only_quat_x", "mocap_only_quat_y", "mocap_only_quat_z", "mocap_only_quat_w", "fault_flags", "safe_state",
    "plan_timing_shift", "position_innovation", "velocity_innovation", "swing_xy_fraction", "step_aborts"};

void setGains(Task& t, const TaskGains& g, int first) {
  for (int i = 0; i < t.dim(); ++i) {
    t.kp[i] = g.kp[first + i];
    t.ki[i] = g.ki[first + i];
    t.kd[i] = g.kd[first + i];
  }
  t.integral_limit.setConstant(0.05);
}

// Third-order polynomial with p(0) = p0, p'(0) = v0, p(T) = p1, p'(T) = v1; held (moving at v1)
// after T. Returns position, velocity and acceleration.
double cubic(double p0, double v0, double p1, double v1, double T, double t, double& vel, double& acc) {
  if (t <= 0.0) { vel = v0; acc = 0.0; return p0; }
  if (t >= T) { vel = v1; acc = 0.0; return p1 + v1 * (t - T); }
  const double D = p1 - p0;
  const double c = (3.0 * D - (2.0 * v0 + v1) * T) / (T * T);
  const double d = (-2.0 * D + (v0 + v1) * T) / (T * T * T);
  vel = v0 + 2 * c * t + 3 * d * t * t;
  acc = 2 * c + 6 * d * t;
  return p0 + v0 * t + c * t * t + d * t * t * t;
}

// Fifth-order polynomial with p(0) = p0, p'(0) = v0, p''(0) = a0, p(T) = p1, p'(T) = v1,
// p''(T) = 0: the commanded acceleration, and so the joint torque reference, has no step at
// either end (nor at a re-plan, which starts a new one from the old one's state).
double quintic(double p0, double v0, double a0, double p1, double v1, double T, double t, double& vel, double& acc) {
  if (t <= 0.0) { vel = v0; acc = a0; return p0; }
  if (t >= T) { vel = v1; acc = 0.0; return p1 + v1 * (t - T); }
  const double V0 = v0 * T, A0 = 0.5 * a0 * T * T, s = t / T;
  // the remaining position, velocity and acceleration conditions at s = 1, solved for b3..b5
  const double P = p1 - p0 - V0 - A0, Q = v1 * T - V0 - 2 * A0, R = -2 * A0;
  const double b3 = 10 * P - 4 * Q + 0.5 * R, b4 = -15 * P + 7 * Q - R, b5 = 6 * P - 3 * Q + 0.5 * R;
  vel = (V0 + 2 * A0 * s + 3 * b3 * s * s + 4 * b4 * s * s * s + 5 * b5 * s * s * s * s) / T;
  acc = (2 * A0 + 6 * b3 * s + 12 * b4 * s * s + 20 * b5 * s * s * s) / (T * T);
  return p0 + V0 * s + A0 * s * s + b3 * s * s * s + b4 * s * s * s * s + b5 * s * s * s * s * s;
}

}  // namespace

const char* WalkingBehavior::telemetryName(int i) { return kNames[i]; }

WalkingBehavior::WalkingBehavior(WalkingOptions options) : opt_(std::move(options)) {
  RobotModelOptions mo;
  mo.tracked_frames = {"lfoot", "rfoot"};
  mo.armature = opt_.armature;
  model_ = std::make_unique<RobotModel>(opt_.urdf, mo);
  lfoot_ = model_->trackedFrameIndex("lfoot");
  rfoot_ = model_->trackedFrameIndex("rfoot");
  StateEstimatorOptions eo;
  eo.led_pattern = opt_.estimator.led_pattern;
  eo.foot_frames = {lfoot_, rfoot_};
  eo.lambda = opt_.estimator.lambda;
  state_ = std::make_unique<StateSource>(*model_, eo, opt_.estimator.use_truth_state);
  for (const TaskGains* g : {&opt_.dual_gains, &opt_.single_gains}) {
    const Eigen::Index n = g == &opt_.dual_gains ? 4 : 6;
    if (g->kp.size() != n || g->ki.size() != n || g->kd.size() != n)
      throw std::invalid_argument("WalkingBehavior: dual gains need 4 entries (kp, ki, kd), single gains 6");
  }
  if (!std::isfinite(opt_.timing.abort_margin) || !(opt_.timing.abort_landing > 0.0 && opt_.timing.abort_landing <= 1.0))
    throw std::invalid_argument("WalkingBehavior: abort_margin must be a finite number of metres and abort_landing in (0, 1] s, got " +
                                std::to_string(opt_.timing.abort_margin) + " and " + std::to_string(opt_.timing.abort_landing));
  WboscOptions wo;
  wo.dt = opt_.dt;
  wo.torque_limit = opt_.torque_limit_stance;
  dual_ = std::make_unique<WboscController>(
      *model_, std::vector<ContactSpec>{{"lfoot"}, {"rfoot"}},
      std::vector<TaskSpec>{{"com", TaskType::kCom, "", {2}, 0}, {"body", TaskType::kOrientation, "", {2, 1, 0}, 0}}, wo);
  dual_->internal_force_mode = InternalForceMode::kUserReference;
  setGains(dual_->task(0), opt_.dual_gains, 0);
  setGains(dual_->task(1), opt_.dual_gains, 1);
  auto single = [&](const char* stance, const char* swing) {
    auto c = std::make_unique<WboscController>(
        *model_, std::vector<ContactSpec>{{stance}},
        std::vector<TaskSpec>{{"com", TaskType::kCom, "", {2}, 0},
                              {"body", TaskType::kOrientation, "", {1, 0}, 0},
                              {"swing", TaskType::kFramePosition, swing, {0, 1, 2}, 0}},
        wo);
    setGains(c->task(0), opt_.single_gains, 0);
    setGains(c->task(1), opt_.single_gains, 1);
    setGains(c->task(2), opt_.single_gains, 3);
    c->task(2).integral_limit.setConstant(0.02);
    return c;
  };
  single_left_ = single("lfoot", "rfoot");
  single_right_ = single("rfoot", "lfoot");
  const double h0 = opt_.planner.com_height > 0 ? opt_.planner.com_height : 0.8;
  terrain_ = std::make_unique<Terrain>(opt_.terrain, opt_.terrain_options);  // validates the map
  terrain_->comSurface().setOffset(h0);
  pip_ = std::make_unique<PrismaticInvertedPendulum>(terrain_->comSurface());
  planner_ = std::make_unique<PhaseSpacePlanner>(*pip_);
  tau_ = Eigen::VectorXd::Zero(model_->numActuated());
  swing_left_ = opt_.first_swing_left;
  com_height_ = h0;
  monitor_.configure(model_->numActuated(), opt_.faults);
  last_torque_ = JointVector::Zero(model_->numActuated());
}

void WalkingBehavior::provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept {
  state_->provideTruth(q, v);
}

void WalkingBehavior::enter(WalkPhase phase, double time) noexcept {
  phase_ = phase;
  phase_start_ = time;
  switch (phase) {
    case WalkPhase::kLiftTransition: {
      // eq. 2 from the last dual-support torque: the lifting foot's reaction force
      transition_force_ = dual_->transitionForce(swing_left_ ? 0 : 1);
      lift_start_ = model_->framePosition(swingFootFrame());
      // clear the terrain within a step's reach: the highest ground within ±reach along x and
      // ±0.05 m along y of the lift-off point, above the lift-off ground (from the height map)
      {
        const double r = opt_.swing.reach, x = lift_start_[0], y = lift_start_[1];
        lift_clearance_ = std::max(0.0, terrain_->maxGround(x - r, x + r, y - 0.05, y + 0.05) - terrain_->ground(x, y));
      }
      shapeLifting();
      WboscController& c = swing_left_ ? *single_right_ : *single_left_;
      c.resetIntegrals();
      break;
    }
    case WalkPhase::kLifting:
      planned_ = false;
      early_ = 0.0;
      leading_ = false;
      if (opt_.swing.plan_at_liftoff && opt_.swing.early_landing_travel >= 0.0) {
        // a push's recovery step is known now: where it is already wide, the foot leads toward it
        planStep(time);
        planned_ = false;  // the nominal plan at plan_fraction still runs
        if (wideStep()) {
          leading_ = true;
          lift_lead_ = landing_target_.head<2>() - lift_start_.head<2>() - lift_shift_;
        }
      }
      break;
    case WalkPhase::kLanding: {
      WboscController& c = swing_left_ ? *single_right_ : *single_left_;
      landing_start_ = c.task(2).desired_position;
      segment_start_ = 0.0;
      segment_velocity_.setZero();
      segment_acceleration_.setZero();
      if (!planned_) planStep(time);
      shapeLanding();
      break;
    }
    case WalkPhase::kLandTransition: {
      touchdown_point_ = model_->framePosition(swingFootFrame());
      touchdown_time_ = time;
      landed_foot_ = swing_left_ ? 0 : 1;
      // run the dual-support controller once for f_dual->single of the foot that just landed
      {
        const Eigen::Vector3d c = model_->comPosition();
        dual_->task(0).desired_position[0] = terrain_->comSurface().height(c[0], c[1]);
      }
      if (dual_->compute(*model_) == Status::kOk) transition_force_ = dual_->transitionForce(swing_left_ ? 0 : 1);
      telemetry_[33] = time;
      break;
    }
    case WalkPhase::kDual:
      dual_->resetIntegrals();
      aborted_ = abort_used_ = false;
      break;
    default:
      break;
  }
}

bool WalkingBehavior::disturbed(double time) noexcept {
  // the plan's own prediction of the CoM now: the pendulum on the stance foot from the state the
  // plan started from (bounded work: at most the landing's length in 4 ms RK4 steps)
  last_check_ = time;
  // a sensor the velocity estimate rests on is flagged (a frozen encoder's noisy substitute rate, a
  // rejected gyro sample): too uncertain to re-plan from. Not a distrusted contact switch: the
  // phase stands in for it as well as the switch did, and hard pushes raise that flag (latched)
  // in unfaulted runs (71 of the 1000 push-envelope runs), where re-planning is what recovers.
  constexpr unsigned kEstimateFaults = (1u << static_cast<int>(Fault::kEncoderFrozen)) |
                                       (1u << static_cast<int>(Fault::kGyroSpike)) |
                                       (1u << static_cast<int>(Fault::kGyroSaturation));
  if (monitor_.flags() & kEstimateFaults) return false;
  // the odometry and the motion capture disagree: the odometry is corrupted (not yet flagged).
  // (With the true state given to the robot the re-plan does not rest on the estimate.)
  if (odometryDisagrees(opt_.timing.replan_consistency)) return false;
  const PipState predicted = pip_->integrate(plan_state_, plan_pivot_[0], plan_pivot_[1], plan_pivot_[2], time - last_plan_);
  const Eigen::Vector3d v = model_->comVelocity();
  return std::hypot(v[0] - predicted.dx, v[1] - predicted.dy) > opt_.timing.replan_velocity_error;
}

bool WalkingBehavior::odometryDisagrees(double bound) const noexcept {
  return bound > 0.0 && !opt_.estimator.use_truth_state &&
         state_->estimator().velocityInnovation().head<2>().norm() > bound;
}

bool WalkingBehavior::restep() const noexcept {
  if (opt_.timing.restep_margin < 0.0) return false;
  // the decision rests on the velocity estimate just after a touchdown, when a foot's bounce can
  // corrupt the leg odometry (0.39 m/s estimated against 0.22 true, push-envelope run 77): as the
  // re-plan, not while the odometry and the motion capture disagree; the feet alternate then
  if (odometryDisagrees(opt_.timing.restep_consistency)) return false;
  double omega;  // outward of the foot that has just landed
  return captureOutward(swingFootFrame(), swing_left_ ? 1.0 : -1.0, omega) > opt_.timing.restep_margin;
}

double WalkingBehavior::captureOutward(int foot_frame, double side, double& omega) const noexcept {
  const Eigen::Vector3d c = model_->comPosition(), v = model_->comVelocity();
  const Eigen::Vector3d foot = model_->framePosition(foot_frame);
  const double h = std::max(c[2] - (foot[2] - opt_.foot_radius), 0.3);
  omega = std::sqrt(pip_->gravity() / h);
  return side * (c[1] + v[1] / omega - foot[1]);
}

bool WalkingBehavior::abortStep(double t) const noexcept {
  if (opt_.timing.abort_margin < 0.0 || odometryDisagrees(opt_.timing.restep_consistency)) return false;
  const double side = swing_left_ ? -1.0 : 1.0;  // outward of the stance foot
  double w;
  if (captureOutward(stanceFootFrame(), side, w) <= opt_.timing.abort_margin) return false;
  const Eigen::Vector3d c = model_->comPosition(), v = model_->comVelocity();
  const Eigen::Vector3d stance = model_->framePosition(stanceFootFrame());
  // Both ways on to the stance foot's own step, on the linear pendulum (from the state now; the
  // double-support phases coast, as the planner's dual_time): on, the swinging foot lands at the
  // nominal switch beside the stance foot (the reach box's inner bound) and along x where the
  // planner's reversal rule puts it (x + ẋ coth(ω t′_x)/ω at the switch, within ±max_step_x), and
  // the stance foot then swings over it; aborted, the swinging foot is down at its lift-off point
  // after abort_landing (in the lift transition: at once) and the stance foot swings over it.
  // Abort where that leaves the smaller CoM velocity when the stance foot lands (the smaller step
  // it must take beyond the CoM): a wide stance makes the aborted way's pivot far and its
  // divergence fast, and a diagonal push needs the swinging foot's step along x.
  const WalkingTiming& T = opt_.timing;
  const PlannerParams& P = opt_.planner.params;
  auto pendulum = [w](Eigen::Vector2d& p, Eigen::Vector2d& dp, const Eigen::Vector2d& pivot, double dt) {
    const double ch = std::cosh(w * dt), sh = std::sinh(w * dt);
    const Eigen::Vector2d d = p - pivot;
    p = pivot + d * ch + dp / w * sh;
    dp = d * w * sh + dp * ch;
  };
  const double coast = 2 * T.transition + T.dual_support, swing = T.lifting + T.landing;
  const Eigen::Vector2d foot = stance.head<2>(), lifted = lift_start_.head<2>();
  Eigen::Vector2d pa = c.head<2>(), va = v.head<2>(), pb = pa, vb = va;
  if (phase_ == WalkPhase::kLiftTransition) {
    pendulum(pa, va, foot, std::max(0.0, T.transition - t) + swing);
    pb += vb * T.transition;  // the other foot's lift transition, the swinging one still down
  } else {
    pendulum(pa, va, foot, std::max(0.0, T.lifting - t) + T.landing);
    pendulum(pb, vb, foot, T.abort_landing);
    pb += vb * coast;
  }
  const double reach_x = pa[0] + va[0] / (w * std::tanh(w * std::max(P.t_prime_x, 1e-3)));
  const Eigen::Vector2d beside(std::clamp(reach_x, pa[0] - P.max_step_x, pa[0] + P.max_step_x),
                               stance[1] - side * P.min_foot_separation);
  pa += va * coast;
  pendulum(pa, va, beside, swing);
  pendulum(pb, vb, lifted, swing);
  return vb.norm() < va.norm();
}

void WalkingBehavior::planStep(double time) noexcept {
  // time to the nominal switch (touchdown): the rest of the lifting phase plus the landing (when
  // the plan is only made on entering the landing, the landing alone)
  const double t_plan = time - phase_start_;
  const WalkingTiming& T = opt_.timing;
  const double time_to_switch =
      phase_ == WalkPhase::kLanding ? std::max(0.0, T.landing + early_ - t_plan) : std::max(0.0, T.lifting - t_plan) + T.landing;
  const Eigen::Vector3d com = model_->comPosition();
  const Eigen::Vector3d vcom = model_->comVelocity();
  const Eigen::Vector3d stance = model_->framePosition(stanceFootFrame());
  PlannerParams p = opt_.planner.params;
  // adaptive step timing (off by default): the switch may come no sooner than the rest of the
  // lifting plus the shortest landing (planner.min_time_to_switch); the landing phase takes the shift
  const double rest_lifting = phase_ == WalkPhase::kLanding ? 0.0 : std::max(0.0, T.lifting - t_plan);
  p.min_time_to_switch = rest_lifting + opt_.planner.params.min_time_to_switch;
  const double elapsed = std::max(0.0, time - T.release_time);
  p.goal_x = opt_.planner.params.goal_x + opt_.planner.goal_speed * elapsed;
  if (opt_.planner.goal_speed > 0) p.goal_x = std::min(p.goal_x, opt_.planner.goal_x_end);
  telemetry_[32] = p.goal_x;
  const PipState now{com[0], vcom[0], com[1], vcom[1]};
  // the pendulum's pivot is the ground under the stance foot
  const Eigen::Vector3d pivot(stance[0], stance[1], stance[2] - opt_.foot_radius);
  // the next pivot's height: first the smoothed ground under the CoM; then, where the map's
  // ground at that footstep differs by more than 5 mm (a step up or down), the plan once more
  // with the footstep's own ground (the pendulum after the switch is as long as it will be)
  const int side = swing_left_ ? 1 : -1;
  const double z_guess = terrain_->smoothGround(com[0], com[1]);
  plan_ = planner_->plan(now, pivot, time_to_switch, side, z_guess, p);
  // off the map's edges (a riser, a stair's nosing): the nearest point at least edge_keepout away;
  // the landing height is the map's own there
  plan_.footstep = terrain_->keepOffEdges(plan_.footstep[0], plan_.footstep[1]);
  const double z_foot = terrain_->ground(plan_.footstep[0], plan_.footstep[1]);
  if (opt_.planner.pivot_at_footstep && std::abs(z_foot - z_guess) > 0.005) {
    const int first_iterations = plan_.iterations;
    plan_ = planner_->plan(now, pivot, time_to_switch, side, z_foot, p);
    plan_.footstep = terrain_->keepOffEdges(plan_.footstep[0], plan_.footstep[1]);
    plan_.iterations += first_iterations;
  }
  // a step down toward the goal: not so close to the ground it steps down from that a short
  // landing meets its corner. Not a step back (the planner's correction against the walk, as
  // at a riser the CoM stalls at: lengthening it stalls the CoM longer)
  if ((plan_.footstep[0] - lift_start_[0]) * (p.goal_x - com[0]) > 0.0)
    plan_.footstep = terrain_->keepBeyondDrop(plan_.footstep[0], plan_.footstep[1], lift_start_[0], lift_start_[1],
                                              opt_.foot_radius);
  const double gx = plan_.footstep[0], gy = plan_.footstep[1];
  landing_target_ = Eigen::Vector3d(gx, gy, terrain_->ground(gx, gy) + opt_.foot_radius);
  planned_ = true;
  last_plan_ = last_check_ = time;
  plan_state_ = now;
  plan_pivot_ = pivot;
  telemetry_.segment<2>(9) = plan_.footstep;
  telemetry_[11] = plan_.switch_state.x;
  telemetry_[12] = plan_.switch_state.dx;
  telemetry_[13] = plan_.switch_state.y;
  telemetry_[14] = plan_.switch_state.dy;
  telemetry_[15] = time;
  telemetry_[16] = plan_.iterations;
  telemetry_[17] = plan_.clamped ? 1.0 : 0.0;
  telemetry_[18] = plan_.extension;
  telemetry_[50] = plan_.timing_shift;
  landing_end_ = T.landing + early_ + plan_.extension + plan_.timing_shift;
}

double WalkingBehavior::landingAxis(int k, double T, double ts, double& vel, double& acc) const noexcept {
  // z over the whole segment, arriving with the touchdown speed; x, y over xy_fraction_ of it
  const double v1 = k == 2 ? -opt_.swing.touchdown_speed : 0.0;
  const double Tk = k == 2 ? T : xy_fraction_ * T;
  const double p0 = landing_start_[k], v0 = segment_velocity_[k], a0 = segment_acceleration_[k];
  return opt_.swing.quintic ? quintic(p0, v0, a0, landing_target_[k], v1, Tk, ts, vel, acc)
                            : cubic(p0, v0, landing_target_[k], v1, Tk, ts, vel, acc);
}

void WalkingBehavior::shapeLanding() noexcept {
  // The landing segment runs from landing_start_ (with segment_velocity_, _acceleration_) to
  // landing_target_. Ground under the foot that is higher than the landing point's own (an edge
  // the foot steps down from, a riser it steps up onto) is an obstacle: the foot's lowest point
  // must pass path_clearance above it (also horizontally: the foot's box is widened by as much).
  // The largest xy fraction that clears is taken; where none does, the one that clears most.
  xy_fraction_ = 1.0;
  const double d = opt_.swing.path_clearance;
  if (d < 0.0) return;
  constexpr std::array<double, 4> kFractions{1.0, 0.85, 0.7, 0.55};
  constexpr int kSamples = 16;
  const double T = std::max(landing_end_ - segment_start_, 0.05), r = opt_.foot_radius, b = r + d;
  const double z_land = terrain_->ground(landing_target_[0], landing_target_[1]);
  double best = -std::numeric_limits<double>::infinity(), best_fraction = 1.0;
  for (const double f : kFractions) {
    xy_fraction_ = f;
    double worst = std::numeric_limits<double>::infinity();
    for (int i = 1; i < kSamples; ++i) {
      const double ts = T * i / kSamples;
      double v, a;
      const double x = landingAxis(0, T, ts, v, a), y = landingAxis(1, T, ts, v, a), z = landingAxis(2, T, ts, v, a);
      const double g = terrain_->maxGround(x - b, x + b, y - b, y + b);
      if (g > z_land + d) worst = std::min(worst, z - r - g);
    }
    if (worst >= d) return;  // clears (or meets no obstacle) with this fraction
    if (worst > best) { best = worst; best_fraction = f; }
  }
  xy_fraction_ = best_fraction;
}

void WalkingBehavior::shapeLifting() noexcept {
  // Ground higher than the lift-off ground by more than d within r + d of the foot's centre along
  // x or y (a riser beside the foot: the sphere would rub up its face) moves the rising foot away
  // from it until its sphere is d clear: the nearest such ground on each side, at 2 mm steps.
  lift_shift_.setZero();
  const double d = opt_.swing.path_clearance;
  if (d < 0.0) return;
  const double r = opt_.foot_radius, reach = r + d, x = lift_start_[0], y = lift_start_[1];
  const double z0 = terrain_->ground(x, y) + d;
  constexpr int kSteps = 16;
  auto nearest = [&](int axis, double sign) {  // distance to the nearest wall on that side (reach: none)
    for (int i = 0; i <= kSteps; ++i) {
      const double a = sign * reach * i / kSteps;
      const double g = axis == 0 ? terrain_->maxGround(x + a, x + a, y - r, y + r) : terrain_->maxGround(x - r, x + r, y + a, y + a);
      if (g > z0) return reach * i / kSteps;
    }
    return reach;
  };
  for (int axis = 0; axis < 2; ++axis) {
    const double back = nearest(axis, -1.0), front = nearest(axis, 1.0);
    if (back < reach && front >= reach) lift_shift_[axis] = reach - back;    // only one side: away from it
    if (front < reach && back >= reach) lift_shift_[axis] = -(reach - front);
  }
}

void WalkingBehavior::landFromLifting(double time, double landing_end) noexcept {
  Task& swing = (swing_left_ ? *single_right_ : *single_left_).task(2);
  swingReference(time, swing);
  enter(WalkPhase::kLanding, time);  // starts the polynomial at the reference's position
  landing_end_ = landing_end;
  segment_velocity_ = swing.desired_velocity;
  segment_acceleration_ = swing.desired_acceleration;
  shapeLanding();
}

void WalkingBehavior::swingReference(double time, Task& swing) noexcept {
  const double t = time - phase_start_;
  swing.desired_velocity.setZero();
  swing.desired_acceleration.setZero();
  if (phase_ == WalkPhase::kLiftTransition) {
    swing.desired_position = lift_start_;
  } else if (phase_ == WalkPhase::kLifting) {
    const double T = opt_.timing.lifting, s = std::clamp(t / T, 0.0, 1.0);
    swing.desired_position = lift_start_;
    // away from a riser beside the lift-off point over the first half of the lifting (shapeLifting)
    if (lift_shift_.squaredNorm() > 0.0) {
      double v, a;
      const double q = quintic(0.0, 0.0, 0.0, 1.0, 0.0, 0.5 * T, t, v, a);
      swing.desired_position.head<2>() += q * lift_shift_;
      swing.desired_velocity.head<2>() += v * lift_shift_;
      swing.desired_acceleration.head<2>() += a * lift_shift_;
    }
    // toward a wide step's lift-off plan, over the whole swing (plan_at_liftoff)
    if (leading_) {
      double v, a;
      const double q = quintic(0.0, 0.0, 0.0, 1.0, 0.0, T + opt_.timing.landing, t, v, a);
      swing.desired_position.head<2>() += q * lift_lead_;
      swing.desired_velocity.head<2>() += v * lift_lead_;
      swing.desired_acceleration.head<2>() += a * lift_lead_;
    }
    // at least lift_height above the lift-off ground and clearance above the highest ground within reach
    const double H = std::max(opt_.swing.lift_height, lift_clearance_ + opt_.swing.clearance);
    if (opt_.swing.quintic) {
      double v, a;
      swing.desired_position[2] = quintic(lift_start_[2], 0.0, 0.0, lift_start_[2] + H, 0.0, T, t, v, a);
      swing.desired_velocity[2] = v;
      swing.desired_acceleration[2] = a;
    } else {
      swing.desired_position[2] += H * (3 * s * s - 2 * s * s * s);
      swing.desired_velocity[2] = H * (6 * s - 6 * s * s) / T;
    }
  } else if (phase_ == WalkPhase::kLanding) {
    // a third-order (with swing.quintic: fifth-order) polynomial to the landing point, arriving
    // with a small downward speed; after
    // the nominal time the foot keeps descending until the switch closes (late touchdown)
    // (from the re-plan's start with the reference's state there)
    // (x, y over xy_fraction_ of it where the path must clear an edge: shapeLanding)
    const double T = std::max(landing_end_ - segment_start_, 0.05), ts = t - segment_start_;
    for (int k = 0; k < 3; ++k) {
      double v, a;
      swing.desired_position[k] = landingAxis(k, T, ts, v, a);
      swing.desired_velocity[k] = v;
      swing.desired_acceleration[k] = a;
    }
  } else if (phase_ == WalkPhase::kLandTransition) {
    swing.desired_position = touchdown_point_;
  }
}

void WalkingBehavior::tick(double time, const SensorReadings& in, RobotCommand& out) noexcept {
  const int na = model_->numActuated();
  out.torque.setZero(na);
  for (auto& s : out.swing_leg) s = false;
  // feet the state machine knows to be on the ground: both in dual support and the transitions,
  // only the stance foot while the other one swings
  std::array<bool, kMaxContacts> stance{};
  const bool single = phase_ == WalkPhase::kLifting || phase_ == WalkPhase::kLanding;
  stance[0] = !single || !swing_left_;
  stance[1] = !single || swing_left_;
  // ---- fault checks: the phase's feet and their kinematic clearance from the last model update
  std::array<double, kMaxContacts> clearance;
  clearance.fill(std::numeric_limits<double>::quiet_NaN());
  if (model_->updated()) {
    for (int c = 0; c < 2; ++c) {
      const Eigen::Vector3d p = model_->framePosition(c == 0 ? lfoot_ : rfoot_);
      clearance[static_cast<std::size_t>(c)] = p[2] - opt_.foot_radius - terrain_->ground(p[0], p[1]);
    }
  }
  monitor_.check(time, in, stance, clearance, state_->estimator().lastFrameStamp(), last_torque_, released_, clean_);
  telemetry_[48] = monitor_.flags();
  if (monitor_.safe()) {
    // the safe state: joint damping only, for good (no stepping, no integral action)
    monitor_.safeCommand(clean_, na, out);
    last_torque_ = out.torque;
    telemetry_[49] = 1.0;
    return;
  }
  if (landed_foot_ >= 0 && time - touchdown_time_ < opt_.estimator.settle_time)
    stance[static_cast<std::size_t>(landed_foot_)] = false;
  if (!state_->update(time, clean_, *model_, &stance)) return;
  const Eigen::Matrix3d R = model_->baseRotation();
  monitor_.checkTilt(time, R, released_);
  if (monitor_.safe()) {
    monitor_.safeCommand(clean_, na, out);
    last_torque_ = out.torque;
    telemetry_[48] = monitor_.flags();
    telemetry_[49] = 1.0;
    return;
  }
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  if (!started_) {
    // the CoM height surface starts at the height the robot is held at above the smoothed
    // ground (unless configured)
    started_ = true;
    if (opt_.planner.com_height <= 0) {
      const Eigen::Vector3d c = model_->comPosition();
      com_height_ = c[2] - terrain_->smoothGround(c[0], c[1]);
      terrain_->comSurface().setOffset(com_height_);
    }
  }
  if (!released_ && time >= opt_.timing.release_time) {
    released_ = true;
    yaw_ref_ = 0.0;
    enter(WalkPhase::kDual, time);
  }
  // ---- phase transitions
  const double t = time - phase_start_;
  const bool swing_contact = clean_.contact[swing_left_ ? 0 : 1];
  switch (phase_) {
    case WalkPhase::kDual:
      if (released_ && t >= opt_.timing.dual_support) enter(WalkPhase::kLiftTransition, time);
      break;
    case WalkPhase::kLiftTransition:
      if (!abort_used_ && abortStep(t)) {
        // the foot still on the ground could only land beside the stance foot: the other one lifts
        ++aborts_;
        abort_used_ = true;
        swing_left_ = !swing_left_;
        enter(WalkPhase::kLiftTransition, time);
      } else if (t >= opt_.timing.transition) {
        enter(WalkPhase::kLifting, time);
      }
      break;
    case WalkPhase::kLifting:
      if (!abort_used_ && abortStep(t)) {
        // put the foot back down at its lift-off point, soon; the stance foot steps next
        ++aborts_;
        aborted_ = abort_used_ = true;
        landing_target_ = Eigen::Vector3d(lift_start_[0], lift_start_[1],
                                          terrain_->ground(lift_start_[0], lift_start_[1]) + opt_.foot_radius);
        planned_ = true;
        early_ = 0.0;
        landFromLifting(time, opt_.timing.abort_landing);
        break;
      }
      if (!planned_ && t >= opt_.timing.plan_fraction * opt_.timing.lifting) {
        planStep(time);
        if (opt_.swing.early_landing_travel >= 0.0 && t < opt_.timing.lifting &&
            (leading_ || wideStep())) {
          // a wide step: the landing polynomial starts now, from the lifting reference's state
          early_ = opt_.timing.lifting - t;
          landFromLifting(time, landing_end_ + early_);
          break;
        }
      }
      if (t >= opt_.timing.lifting) enter(WalkPhase::kLanding, time);
      break;
    case WalkPhase::kLanding:
      if ((swing_contact && t >= 0.3 * landing_end_) || t >= landing_end_ + opt_.timing.max_late) {
        enter(WalkPhase::kLandTransition, time);
      } else if (opt_.timing.replan_velocity_error > 0.0 && !swing_contact && !aborted_ &&
                 time - last_check_ >= opt_.timing.replan_period && t <= opt_.timing.landing + early_ - opt_.timing.replan_until &&
                 disturbed(time)) {
        // re-plan from this state; the landing polynomial continues from the reference's
        // position, velocity and acceleration now
        WboscController& sc = swing_left_ ? *single_right_ : *single_left_;
        swingReference(time, sc.task(2));
        landing_start_ = sc.task(2).desired_position;
        segment_velocity_ = sc.task(2).desired_velocity;
        segment_acceleration_ = sc.task(2).desired_acceleration;
        segment_start_ = t;
        planStep(time);
        shapeLanding();
      }
      break;
    case WalkPhase::kLandTransition:
      if (t >= opt_.timing.transition) {
        ++steps_;
        if (aborted_ || !restep()) swing_left_ = !swing_left_;
        enter(WalkPhase::kDual, time);
      }
      break;
    default:
      break;
  }
  // ---- the controller of the phase
  const Eigen::Vector3d com = model_->comPosition();
  const double z_des = terrain_->comSurface().height(com[0], com[1]);
  WboscController* c = dual_.get();
  double w = 0.0;
  if (phase_ == WalkPhase::kStartup || phase_ == WalkPhase::kDual) {
    dual_->task(0).desired_position[0] = z_des;
    dual_->task(1).desired_rotation = Eigen::AngleAxisd(yaw_ref_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  } else {
    c = swing_left_ ? single_right_.get() : single_left_.get();
    c->task(0).desired_position[0] = z_des;
    // pitch and roll about the current heading: yaw is not controllable on one point foot
    c->task(1).desired_rotation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    Task& swing = c->task(2);
    swingReference(time, swing);
    swing.feedforward_force.setZero();
    if (phase_ == WalkPhase::kLiftTransition) w = std::clamp(1.0 - t / opt_.timing.transition, 0.0, 1.0);
    if (phase_ == WalkPhase::kLandTransition) w = std::clamp(t / opt_.timing.transition, 0.0, 1.0);
    swing.feedforward_force = w * transition_force_;  // f_trans = w f_dual->single (eq. 1)
    telemetry_.segment<3>(22) = swing.desired_position;
    telemetry_.segment<3>(19) = landing_target_;
  }
  const Status status = c->compute(*model_);
  tau_ = c->torque();
  if (!tau_.allFinite()) {
    // never command garbage: a non-finite torque is a software fault -> the safe state
    monitor_.enterSafe(time, FaultMonitor::kBadTorque);
    monitor_.safeCommand(clean_, na, out);
    last_torque_ = out.torque;
    telemetry_[48] = monitor_.flags();
    telemetry_[49] = 1.0;
    return;
  }
  out.torque = tau_;
  last_torque_ = tau_;
  if (phase_ == WalkPhase::kLifting || phase_ == WalkPhase::kLanding) {
    const int first = swing_left_ ? 0 : na / 2;
    for (int j = first; j < first + na / 2; ++j) out.swing_leg[static_cast<std::size_t>(j)] = true;
  }
  // ---- telemetry
  telemetry_[0] = static_cast<double>(phase_);
  telemetry_[1] = swing_left_ ? 1.0 : 0.0;
  telemetry_[2] = steps_;
  telemetry_.segment<3>(3) = com;
  telemetry_.segment<3>(6) = model_->comVelocity();
  telemetry_.segment<4>(25) = Eigen::Quaterniond(state_->estimator().rotation()).coeffs();  // the estimator's, always
  telemetry_[29] = static_cast<double>(status);
  telemetry_[30] = w;
  telemetry_[31] = z_des;
  telemetry_[34] = released_ ? 1.0 : 0.0;
  telemetry_[35] = static_cast<double>(state_->estimator().status());
  telemetry_.segment<3>(36) = model_->framePosition(swingFootFrame());
  int deficit = 0;
  for (const auto& l : c->levels()) deficit += l.dim - l.rank;
  telemetry_[39] = deficit;
  telemetry_[51] = state_->estimator().positionInnovation().head<2>().norm();
  telemetry_[52] = state_->estimator().velocityInnovation().head<2>().norm();
  telemetry_[53] = xy_fraction_;
  telemetry_[54] = aborts_;
  telemetry_.segment<4>(40) = Eigen::Quaterniond(state_->estimator().gyroOnlyRotation()).coeffs();
  telemetry_.segment<4>(44) = Eigen::Quaterniond(state_->estimator().mocapOnlyRotation()).coeffs();
}

}  // namespace wbosc
