#include "wbosc/locomotion/walking_behavior.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string_view>

#include "wbosc/locomotion/dcm_stepper.hpp"
#include "wbosc/locomotion/phase_space_stepper.hpp"

namespace wbosc {

namespace {

constexpr const char* kNames[] = {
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


// every channel's name at its index (a renamed or moved channel fails to compile)
constexpr bool named(int i, std::string_view n) { return std::string_view(kNames[i]) == n; }
namespace T = walk_telemetry;
static_assert(sizeof(kNames) / sizeof(kNames[0]) == T::kCount);
static_assert(named(T::kPhase, "phase") && named(T::kSwingLeft, "swing_left") && named(T::kSteps, "steps") &&
              named(T::kEstCom, "est_com_x") && named(T::kEstComVelocity, "est_com_vx") && named(T::kPlanFoot, "plan_foot_x") &&
              named(T::kPlanSwitchX, "plan_switch_x") && named(T::kPlanSwitchDx, "plan_switch_dx") &&
              named(T::kPlanSwitchY, "plan_switch_y") && named(T::kPlanSwitchDy, "plan_switch_dy") &&
              named(T::kPlanTime, "plan_time") && named(T::kPlanIterations, "plan_iterations") &&
              named(T::kPlanClamped, "plan_clamped") && named(T::kPlanExtension, "plan_extension") &&
              named(T::kSwingTarget, "swing_target_x") && named(T::kSwingDesired, "swing_des_x") &&
              named(T::kEstQuaternion, "est_quat_x") && named(T::kStatus, "status") &&
              named(T::kTransitionWeight, "transition_weight") && named(T::kComHeightDesired, "com_height_des") &&
              named(T::kGoalX, "goal_x") && named(T::kTouchdownTime, "touchdown_time") && named(T::kReleased, "released") &&
              named(T::kEstimatorStatus, "estimator_status") && named(T::kSwingFoot, "swing_x") &&
              named(T::kRankDeficit, "controller_rank_deficit") && named(T::kGyroOnlyQuaternion, "gyro_only_quat_x") &&
              named(T::kMocapOnlyQuaternion, "mocap_only_quat_x") && named(T::kFaultFlags, "fault_flags") &&
              named(T::kSafeState, "safe_state") && named(T::kPlanTimingShift, "plan_timing_shift") &&
              named(T::kPositionInnovation, "position_innovation") && named(T::kVelocityInnovation, "velocity_innovation") &&
              named(T::kSwingXyFraction, "swing_xy_fraction") && named(T::kStepAborts, "step_aborts"),
              "walk_telemetry and kNames disagree");

}  // namespace

std::unique_ptr<StepStrategy> makeStepStrategy(const WalkingOptions& o, const Terrain& terrain) {
  if (o.step_strategy == "phase_space")
    return std::make_unique<PhaseSpaceStepper>(o.timing, o.replanning, o.foot_choice, o.planner, o.foot_radius, terrain);
  if (o.step_strategy == "dcm")
    return std::make_unique<DcmStepper>(o.timing, o.replanning, o.foot_choice, o.planner, o.dcm, o.foot_radius, terrain);
  throw std::invalid_argument("WalkingBehavior: unknown step_strategy '" + o.step_strategy + "' (known: phase_space, dcm)");
}

double transitionWeight(WalkPhase phase, double t, double transition) noexcept {
  if (phase == WalkPhase::kLiftTransition) return std::clamp(1.0 - t / transition, 0.0, 1.0);
  if (phase == WalkPhase::kLandTransition) return std::clamp(t / transition, 0.0, 1.0);
  return 0.0;
}

double transitionNormalForceBound(double w, const Eigen::Vector3d& transition_force) noexcept {
  return w * std::max(0.0, -transition_force[2]);
}

const char* WalkingBehavior::telemetryName(int i) { return kNames[i]; }

WalkingBehavior::WalkingBehavior(WalkingOptions options, const StepStrategyFactory& factory) : opt_(std::move(options)) {
  if (opt_.left_foot == opt_.right_foot)
    throw std::invalid_argument("WalkingOptions: left_foot and right_foot must be two different frames, both are '" +
                                opt_.left_foot + "'");
  RobotModelOptions mo;
  mo.tracked_frames = {opt_.left_foot, opt_.right_foot};
  mo.armature = opt_.armature;
  model_ = loadRobotModel(opt_.urdf, mo, {"WalkingOptions.left_foot", "WalkingOptions.right_foot"});
  lfoot_ = model_->trackedFrameIndex(opt_.left_foot);
  rfoot_ = model_->trackedFrameIndex(opt_.right_foot);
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
  if (!std::isfinite(opt_.foot_choice.abort_margin) || !(opt_.foot_choice.abort_landing > 0.0 && opt_.foot_choice.abort_landing <= 1.0))
    throw std::invalid_argument("WalkingBehavior: abort_margin must be a finite number of metres and abort_landing in (0, 1] s, got " +
                                std::to_string(opt_.foot_choice.abort_margin) + " and " + std::to_string(opt_.foot_choice.abort_landing));
  if (!(opt_.foot_choice.min_pendulum_height > 0.0 && std::isfinite(opt_.foot_choice.min_pendulum_height)))
    throw std::invalid_argument("WalkingBehavior: foot_choice min_pendulum_height must be a positive number of metres, got " +
                                std::to_string(opt_.foot_choice.min_pendulum_height));
  if (!(opt_.swing.min_landing_duration > 0.0 && opt_.swing.min_landing_duration < 1.0) ||
      !(opt_.swing.lateral_reach >= 0.0 && std::isfinite(opt_.swing.lateral_reach)))
    throw std::invalid_argument("WalkingBehavior: swing min_landing_duration must be in (0, 1) s and lateral_reach a "
                                "finite non-negative number of metres, got " + std::to_string(opt_.swing.min_landing_duration) +
                                " and " + std::to_string(opt_.swing.lateral_reach));
  WboscOptions wo;
  wo.dt = opt_.dt;
  wo.torque_limit = opt_.torque_limit_stance;
  const ControllerKind kind = controllerNamed(opt_.controller, "WalkingOptions");
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  dual_ = makeController(
      kind, *model_, std::vector<ContactSpec>{{opt_.left_foot, up, opt_.friction}, {opt_.right_foot, up, opt_.friction}},
      std::vector<TaskSpec>{{"com", TaskType::kCom, "", {2}, 0}, {"body", TaskType::kOrientation, "", {2, 1, 0}, 0}}, wo,
      opt_.qp);
  dual_->internal_force_mode = internalForceModeNamed(opt_.internal_force_method, "WalkingOptions");
  setGains(dual_->task(0), opt_.dual_gains, 0);
  setGains(dual_->task(1), opt_.dual_gains, 1);
  auto single = [&](const std::string& stance, const std::string& swing) {
    auto c = makeController(kind, *model_, std::vector<ContactSpec>{{stance, up, opt_.friction}},
                            std::vector<TaskSpec>{{"com", TaskType::kCom, "", {2}, 0},
                                                  {"body", TaskType::kOrientation, "", {1, 0}, 0},
                                                  {"swing", TaskType::kFramePosition, swing, {0, 1, 2}, 0}},
                            wo, opt_.qp);
    setGains(c->task(0), opt_.single_gains, 0);
    setGains(c->task(1), opt_.single_gains, 1);
    setGains(c->task(2), opt_.single_gains, 3);
    c->task(2).integral_limit.setConstant(0.02);
    return c;
  };
  single_left_ = single(opt_.left_foot, opt_.right_foot);
  single_right_ = single(opt_.right_foot, opt_.left_foot);
  const double h0 = opt_.planner.com_height > 0 ? opt_.planner.com_height : 0.8;
  terrain_ = std::make_unique<Terrain>(opt_.terrain, opt_.terrain_options);  // validates the map
  terrain_->comSurface().setOffset(h0);
  strategy_ = factory ? factory(opt_, *terrain_) : makeStepStrategy(opt_, *terrain_);
  if (!strategy_) throw std::invalid_argument("WalkingBehavior: the step strategy factory returned no strategy");
  SwingTrajectory::Shape shape;
  shape.quintic = opt_.swing.quintic;
  shape.touchdown_speed = opt_.swing.touchdown_speed;
  shape.lifting = opt_.timing.lifting;
  shape.landing = opt_.timing.landing;
  shape.min_landing = opt_.swing.min_landing_duration;
  swing_ = SwingTrajectory(shape);
  tau_ = Eigen::VectorXd::Zero(model_->numActuated());
  swing_left_ = opt_.first_swing_left;
  com_height_ = h0;
  monitor_.configure(model_->numActuated(), opt_.faults);
  last_torque_ = JointVector::Zero(model_->numActuated());
}

void WalkingBehavior::provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept {
  state_->provideTruth(q, v);
}

StepContext WalkingBehavior::context(StepEvent event, double time) const noexcept {
  // a sensor the velocity estimate rests on (a frozen encoder, a rejected gyro sample)
  constexpr unsigned kEstimateFaults = (1u << static_cast<int>(Fault::kEncoderFrozen)) |
                                       (1u << static_cast<int>(Fault::kGyroSpike)) |
                                       (1u << static_cast<int>(Fault::kGyroSaturation));
  StepContext c;
  c.event = event;
  c.time = time;
  c.phase = phase_;
  c.phase_time = time - phase_start_;
  c.swing_left = swing_left_;
  c.com = model_->comPosition();
  c.com_velocity = model_->comVelocity();
  c.stance_foot = model_->framePosition(stanceFootFrame());
  c.swing_foot = model_->framePosition(swingFootFrame());
  c.lift_start = swing_.liftStart();
  c.swing_contact = clean_.contact[swing_left_ ? 0 : 1];
  // (with the true state given to the robot nothing rests on the estimate)
  c.odometry_disagreement = opt_.estimator.use_truth_state ? 0.0 : state_->estimator().velocityInnovation().head<2>().norm();
  c.velocity_faulted = (monitor_.flags() & kEstimateFaults) != 0;
  return c;
}

void WalkingBehavior::enter(WalkPhase phase, double time) noexcept {
  phase_ = phase;
  phase_start_ = time;
  switch (phase) {
    case WalkPhase::kLiftTransition: {
      // eq. 2 from the last dual-support torque: the lifting foot's reaction force
      transition_force_ = dual_->transitionForce(swing_left_ ? 0 : 1);
      const Eigen::Vector3d start = model_->framePosition(swingFootFrame());
      // clear the terrain within a step's reach: the highest ground within ±reach along x and
      // ±lateral_reach along y of the lift-off point, above the lift-off ground (from the height map)
      const double r = opt_.swing.reach, ry = opt_.swing.lateral_reach, x = start[0], y = start[1];
      const double clearance = std::max(0.0, terrain_->maxGround(x - r, x + r, y - ry, y + ry) - terrain_->ground(x, y));
      swing_.lift(start, std::max(opt_.swing.lift_height, clearance + opt_.swing.clearance));
      swing_.setLiftShift(SwingTrajectory::riserShift(*terrain_, start, opt_.swing.path_clearance, opt_.foot_radius));
      WholeBodyController& c = swing_left_ ? *single_right_ : *single_left_;
      c.resetIntegrals();
      break;
    }
    case WalkPhase::kLifting: {
      const StepDecision d = strategy_->decide(context(StepEvent::kLiftoff, time));
      if (d.action != StepDecision::Action::kNone) target_ = d.target;
      if (d.action == StepDecision::Action::kLead)
        swing_.lead(d.target.head<2>() - swing_.liftStart().head<2>() - swing_.liftShift());
      break;
    }
    case WalkPhase::kLanding: {
      // from the reference where the lifting left it, at rest
      SwingPoint from;
      from.position = swingTask().desired_position;
      const StepDecision d = strategy_->decide(context(StepEvent::kLandingStart, time));
      target_ = d.target;
      landFrom(from, 0.0, d.landing_end, d.target);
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
      telemetry_[walk_telemetry::kTouchdownTime] = time;
      break;
    }
    case WalkPhase::kDual:
      dual_->resetIntegrals();
      (void)strategy_->decide(context(StepEvent::kDualSupport, time));
      break;
    default:
      break;
  }
}

void WalkingBehavior::landFrom(const SwingPoint& from, double segment_start, double landing_end,
                               const Eigen::Vector3d& target) noexcept {
  swing_.land(from, segment_start, landing_end, target);
  swing_.setXyFraction(swing_.clearingFraction(*terrain_, opt_.swing.path_clearance, opt_.foot_radius));
}

void WalkingBehavior::swingReference(double time, Task& swing) noexcept {
  const double t = time - phase_start_;
  SwingPoint p;
  if (phase_ == WalkPhase::kLiftTransition) {
    p.position = swing_.liftStart();
  } else if (phase_ == WalkPhase::kLifting) {
    p = swing_.rising(t);
  } else if (phase_ == WalkPhase::kLanding) {
    p = swing_.landing(t);
  } else if (phase_ == WalkPhase::kLandTransition) {
    p.position = touchdown_point_;
  }
  swing.desired_position = p.position;
  swing.desired_velocity = p.velocity;
  swing.desired_acceleration = p.acceleration;
}

SwingPoint WalkingBehavior::referenceNow(double time) noexcept {
  Task& swing = swingTask();
  swingReference(time, swing);
  SwingPoint p;
  p.position = swing.desired_position;
  p.velocity = swing.desired_velocity;
  p.acceleration = swing.desired_acceleration;
  return p;
}

void WalkingBehavior::tick(double time, const SensorReadings& in, RobotCommand& out) noexcept {
  namespace T = walk_telemetry;
  using A = StepDecision::Action;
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
  telemetry_[T::kFaultFlags] = monitor_.flags();
  auto safe = [&] {  // the safe state: joint damping only, for good (no stepping, no integral action)
    monitor_.safeCommand(clean_, na, out);
    last_torque_ = out.torque;
    telemetry_[T::kFaultFlags] = monitor_.flags();
    telemetry_[T::kSafeState] = 1.0;
  };
  if (monitor_.safe()) return safe();
  if (landed_foot_ >= 0 && time - touchdown_time_ < opt_.estimator.settle_time)
    stance[static_cast<std::size_t>(landed_foot_)] = false;
  if (!state_->update(time, clean_, *model_, &stance)) return;
  const Eigen::Matrix3d R = model_->baseRotation();
  monitor_.checkTilt(time, R, released_);
  if (monitor_.safe()) return safe();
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
  // ---- phase transitions; the step strategy decides which foot, where and when
  const double t = time - phase_start_;
  const bool swing_contact = clean_.contact[swing_left_ ? 0 : 1];
  switch (phase_) {
    case WalkPhase::kDual:
      if (released_ && t >= opt_.timing.dual_support) enter(WalkPhase::kLiftTransition, time);
      break;
    case WalkPhase::kLiftTransition:
      if (strategy_->decide(context(StepEvent::kLiftTransition, time)).action == A::kSwapFeet) {
        swing_left_ = !swing_left_;  // the other foot lifts instead
        enter(WalkPhase::kLiftTransition, time);
      } else if (t >= opt_.timing.transition) {
        enter(WalkPhase::kLifting, time);
      }
      break;
    case WalkPhase::kLifting: {
      const StepDecision d = strategy_->decide(context(StepEvent::kLifting, time));
      if (d.action != A::kNone) target_ = d.target;
      if (d.action == A::kLandNow) {
        // the landing starts now, from the lifting reference's position, velocity and acceleration
        const SwingPoint from = referenceNow(time);
        phase_ = WalkPhase::kLanding;
        phase_start_ = time;
        landFrom(from, 0.0, d.landing_end, d.target);
        break;
      }
      if (t >= opt_.timing.lifting) enter(WalkPhase::kLanding, time);
      break;
    }
    case WalkPhase::kLanding:
      if ((swing_contact && t >= 0.3 * swing_.landingEnd()) || t >= swing_.landingEnd() + opt_.timing.max_late) {
        enter(WalkPhase::kLandTransition, time);
      } else {
        const StepDecision d = strategy_->decide(context(StepEvent::kLanding, time));
        if (d.action == A::kRetarget) {
          // a new landing segment from the reference's position, velocity and acceleration now
          target_ = d.target;
          landFrom(referenceNow(time), t, d.landing_end, d.target);
        }
      }
      break;
    case WalkPhase::kLandTransition:
      if (t >= opt_.timing.transition) {
        ++steps_;
        if (!strategy_->decide(context(StepEvent::kTouchdown, time)).step_again) swing_left_ = !swing_left_;
        enter(WalkPhase::kDual, time);
      }
      break;
    default:
      break;
  }
  {
    const StepPlanRecord& r = strategy_->lastPlan();
    telemetry_.segment<2>(T::kPlanFoot) = r.footstep;
    telemetry_[T::kPlanSwitchX] = r.switch_x;
    telemetry_[T::kPlanSwitchDx] = r.switch_dx;
    telemetry_[T::kPlanSwitchY] = r.switch_y;
    telemetry_[T::kPlanSwitchDy] = r.switch_dy;
    telemetry_[T::kPlanTime] = r.time;
    telemetry_[T::kPlanIterations] = r.iterations;
    telemetry_[T::kPlanClamped] = r.clamped ? 1.0 : 0.0;
    telemetry_[T::kPlanExtension] = r.extension;
    telemetry_[T::kPlanTimingShift] = r.timing_shift;
    telemetry_[T::kGoalX] = r.goal_x;
  }
  // ---- the controller of the phase
  const Eigen::Vector3d com = model_->comPosition();
  const double z_des = terrain_->comSurface().height(com[0], com[1]);
  WholeBodyController* c = dual_.get();
  const double w = transitionWeight(phase_, t, opt_.timing.transition);
  const bool transition = phase_ == WalkPhase::kLiftTransition || phase_ == WalkPhase::kLandTransition;
  // a controller that switches contacts by force bounds keeps both feet through the transitions,
  // the lifting or landing foot's normal force bounded by w times its dual-support load (WBLC's
  // relaxed contact)
  const bool bounded = transition && dual_->switchesByForceBounds();
  if (phase_ == WalkPhase::kStartup || phase_ == WalkPhase::kDual || bounded) {
    dual_->task(0).desired_position[0] = z_des;
    dual_->task(1).desired_rotation = Eigen::AngleAxisd(yaw_ref_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    // transition_force_: the foot's f_dual->single, stored at the transition's start
    const double bound = transitionNormalForceBound(w, transition_force_);
    const double inf = std::numeric_limits<double>::infinity();
    dual_->setNormalForceBound(0, bounded && swing_left_ ? bound : inf);
    dual_->setNormalForceBound(1, bounded && !swing_left_ ? bound : inf);
  } else {
    c = swing_left_ ? single_right_.get() : single_left_.get();
    c->task(0).desired_position[0] = z_des;
    // pitch and roll about the current heading: yaw is not controllable on one point foot
    c->task(1).desired_rotation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    Task& swing = c->task(2);
    swingReference(time, swing);
    swing.feedforward_force = w * transition_force_;  // f_trans = w f_dual->single (eq. 1)
    telemetry_.segment<3>(T::kSwingDesired) = swing.desired_position;
    telemetry_.segment<3>(T::kSwingTarget) = target_;
  }
  const Status status = c->compute(*model_);
  tau_ = c->torque();
  if (!tau_.allFinite()) {
    // never command garbage: a non-finite torque is a software fault -> the safe state
    monitor_.enterSafe(time, FaultMonitor::kBadTorque);
    return safe();
  }
  out.torque = tau_;
  last_torque_ = tau_;
  if (phase_ == WalkPhase::kLifting || phase_ == WalkPhase::kLanding) {
    const int first = swing_left_ ? 0 : na / 2;
    for (int j = first; j < first + na / 2; ++j) out.swing_leg[static_cast<std::size_t>(j)] = true;
  }
  writeTelemetry(*c, status, w, z_des);
}

void WalkingBehavior::writeTelemetry(const WholeBodyController& c, Status status, double weight, double z_des) noexcept {
  namespace T = walk_telemetry;
  const StateEstimator& e = state_->estimator();
  telemetry_[T::kPhase] = static_cast<double>(phase_);
  telemetry_[T::kSwingLeft] = swing_left_ ? 1.0 : 0.0;
  telemetry_[T::kSteps] = steps_;
  telemetry_.segment<3>(T::kEstCom) = model_->comPosition();
  telemetry_.segment<3>(T::kEstComVelocity) = model_->comVelocity();
  telemetry_.segment<4>(T::kEstQuaternion) = Eigen::Quaterniond(e.rotation()).coeffs();  // the estimator's, always
  telemetry_[T::kStatus] = static_cast<double>(status);
  telemetry_[T::kTransitionWeight] = weight;
  telemetry_[T::kComHeightDesired] = z_des;
  telemetry_[T::kReleased] = released_ ? 1.0 : 0.0;
  telemetry_[T::kEstimatorStatus] = static_cast<double>(e.status());
  telemetry_.segment<3>(T::kSwingFoot) = model_->framePosition(swingFootFrame());
  telemetry_[T::kRankDeficit] = c.rankDeficit();
  telemetry_[T::kPositionInnovation] = e.positionInnovation().head<2>().norm();
  telemetry_[T::kVelocityInnovation] = e.velocityInnovation().head<2>().norm();
  telemetry_[T::kSwingXyFraction] = swing_.xyFraction();
  telemetry_[T::kStepAborts] = strategy_->aborts();
  telemetry_.segment<4>(T::kGyroOnlyQuaternion) = Eigen::Quaterniond(e.gyroOnlyRotation()).coeffs();
  telemetry_.segment<4>(T::kMocapOnlyQuaternion) = Eigen::Quaterniond(e.mocapOnlyRotation()).coeffs();
}

}  // namespace wbosc
