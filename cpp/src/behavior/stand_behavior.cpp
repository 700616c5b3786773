#include "wbosc/behavior/stand_behavior.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace wbosc {

namespace {
const char* kNames[StandBehavior::kTelemetry] = {
    "est_base_x", "est_base_y", "est_base_z", "est_quat_x", "est_quat_y", "est_quat_z", "est_quat_w",
    "est_com_x", "est_com_y", "est_com_z", "des_com_x", "des_com_z",
    "internal_force_ref", "internal_force_measured", "internal_force_predicted", "status", "released",
    "gyro_only_quat_x", "gyro_only_quat_y", "gyro_only_quat_z", "gyro_only_quat_w",
    "mocap_only_quat_x", "mocap_only_quat_y", "mocap_only_quat_z", "mocap_only_quat_w", "estimator_status",
    "est_com_vx", "est_com_vy", "est_com_vz", "statics_internal_force", "contact_violations", "min_friction_margin",
    "fault_flags", "safe_state"};
}

const char* StandBehavior::telemetryName(int i) { return kNames[i]; }

StandBehavior::StandBehavior(StandOptions options) : opt_(std::move(options)) {
  if (opt_.left_foot == opt_.right_foot)
    throw std::invalid_argument("StandOptions: left_foot and right_foot must be two different frames, both are '" +
                                opt_.left_foot + "'");
  RobotModelOptions mo;
  mo.tracked_frames = {opt_.left_foot, opt_.right_foot};
  mo.armature = opt_.armature;
  model_ = loadRobotModel(opt_.urdf, mo, {"StandOptions.left_foot", "StandOptions.right_foot"});
  StateEstimatorOptions eo;
  eo.led_pattern = opt_.led_pattern;
  eo.foot_frames = {model_->trackedFrameIndex(opt_.left_foot), model_->trackedFrameIndex(opt_.right_foot)};
  eo.lambda = opt_.estimator_lambda;
  state_ = std::make_unique<StateSource>(*model_, eo, opt_.use_truth_state);
  std::vector<TaskSpec> tasks = {{"com", TaskType::kCom, "", {0, 2}, 0},
                                 {"body", TaskType::kOrientation, "", {1, 0}, 0}};
  WboscOptions wo;
  wo.dt = opt_.dt;
  wo.torque_limit = opt_.torque_limit;
  controller_ = makeController(
      controllerNamed(opt_.controller, "StandOptions"), *model_,
      std::vector<ContactSpec>{{opt_.left_foot, opt_.left_normal, opt_.friction}, {opt_.right_foot, opt_.right_normal, opt_.friction}},
      tasks, wo, opt_.qp);
  Task& com = controller_->task(0);
  Task& body = controller_->task(1);
  com.kp << opt_.kp[0], opt_.kp[1];
  com.ki << opt_.ki[0], opt_.ki[1];
  com.kd << opt_.kd[0], opt_.kd[1];
  body.kp << opt_.kp[2], opt_.kp[3];
  body.ki << opt_.ki[2], opt_.ki[3];
  body.kd << opt_.kd[2], opt_.kd[3];
  com.integral_limit.setConstant(0.2);
  body.integral_limit.setConstant(0.05);
  controller_->internal_force_mode = internalForceModeNamed(opt_.internal_force_method, "StandOptions");
  controller_->internal_force_reference[0] = opt_.internal_force;
  controller_->internal_force_gain = opt_.internal_force_gain;
  controller_->internal_force_feedback = opt_.internal_force_feedback;
  monitor_.configure(model_->numActuated(), opt_.faults);
  last_torque_ = JointVector::Zero(model_->numActuated());
}

void StandBehavior::provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept {
  state_->provideTruth(q, v);
}

void StandBehavior::tick(double time, const SensorReadings& in, RobotCommand& out) noexcept {
  out.torque.setZero(model_->numActuated());
  for (auto& s : out.swing_leg) s = false;
  Status status = Status::kNotUpdated;
  // ---- fault checks: both feet are stance feet all along; their clearance is how far each has
  // moved from where it stood at release (the stand knows no terrain)
  const std::array<bool, kMaxContacts> stance{true, true, false, false};
  std::array<double, kMaxContacts> clearance;
  clearance.fill(std::numeric_limits<double>::quiet_NaN());
  if (released_ && model_->updated())
    for (int c = 0; c < 2; ++c)
      clearance[static_cast<std::size_t>(c)] =
          (model_->framePosition(c) - foot_at_release_[static_cast<std::size_t>(c)]).norm();
  monitor_.check(time, in, stance, clearance, state_->estimator().lastFrameStamp(), last_torque_, released_, clean_);
  telemetry_[32] = monitor_.flags();
  if (monitor_.safe()) {
    monitor_.safeCommand(clean_, model_->numActuated(), out);
    last_torque_ = out.torque;
    telemetry_[33] = 1.0;
    return;
  }
  if (state_->update(time, clean_, *model_)) {
    if (!released_ && time >= opt_.release_time) {
      released_ = true;
      release_at_ = time;
      for (int c = 0; c < 2; ++c) foot_at_release_[static_cast<std::size_t>(c)] = model_->framePosition(c);
      com_release_ = model_->comPosition();
      if (opt_.com_height > 0) com_release_[2] = opt_.com_height;
      controller_->resetIntegrals();
      first_released_tick_ = true;
    }
    monitor_.checkTilt(time, model_->baseRotation(), released_);
    if (released_ && monitor_.safe()) {
      monitor_.safeCommand(clean_, model_->numActuated(), out);
      last_torque_ = out.torque;
      telemetry_[32] = monitor_.flags();
      telemetry_[33] = 1.0;
      return;
    }
    if (released_) {
      Task& com = controller_->task(0);
      com_des_ = com_release_;
      com.desired_velocity.setZero();
      com.desired_acceleration.setZero();
      const double te = time - release_at_ - opt_.ellipse_start;
      if ((opt_.ellipse_ax != 0.0 || opt_.ellipse_az != 0.0) && te > 0.0 && opt_.ellipse_period > 0.0) {
        const double w = 2.0 * M_PI / opt_.ellipse_period, ph = w * te;
        com_des_[0] += opt_.ellipse_ax * std::sin(ph);
        com_des_[2] += opt_.ellipse_az * (std::cos(ph) - 1.0);
        com.desired_velocity << opt_.ellipse_ax * w * std::cos(ph), -opt_.ellipse_az * w * std::sin(ph);
        com.desired_acceleration << -opt_.ellipse_ax * w * w * std::sin(ph), -opt_.ellipse_az * w * w * std::cos(ph);
      }
      com.desired_position << com_des_[0], com_des_[2];
      controller_->task(1).desired_rotation.setIdentity();
      if (clean_.spring_torque.size() == model_->numActuated()) controller_->measured_joint_torque = clean_.spring_torque;
      if (first_released_tick_) {
        // method 1 of Sec. IV-B at the release state, reported beside the reference in use
        first_released_tick_ = false;
        const InternalForceMode mode = controller_->internal_force_mode;
        const double reference = controller_->internal_force_reference[0];
        controller_->internal_force_mode = InternalForceMode::kStatics;
        const bool statics_ok = controller_->compute(*model_) == Status::kOk;
        if (statics_ok) statics_force_ = controller_->internal_force_reference[0];
        controller_->internal_force_mode = mode;
        if (mode != InternalForceMode::kStatics) controller_->internal_force_reference[0] = reference;
        if (opt_.internal_force_at_release && (mode == InternalForceMode::kStatics || mode == InternalForceMode::kQp)) {
          // hold the method's value at this state (method 1's is the one just computed)
          const bool ok = mode == InternalForceMode::kStatics ? statics_ok : controller_->compute(*model_) == Status::kOk;
          if (ok) {
            const double held = mode == InternalForceMode::kStatics ? statics_force_ : controller_->internal_force_reference[0];
            controller_->internal_force_mode = InternalForceMode::kUserReference;
            controller_->internal_force_reference[0] = held;
          }
        }
        controller_->resetIntegrals();
      }
      status = controller_->compute(*model_);
      out.torque = controller_->torque();
      if (!out.torque.allFinite()) {  // never command garbage
        monitor_.enterSafe(time, FaultMonitor::kBadTorque);
        monitor_.safeCommand(clean_, model_->numActuated(), out);
        telemetry_[32] = monitor_.flags();
        telemetry_[33] = 1.0;
      }
    }
  }
  last_torque_ = out.torque;
  const Eigen::VectorXd& q = state_->estimator().q();
  telemetry_.head<7>() = q.head<7>();
  telemetry_.segment<3>(7) = model_->updated() ? model_->comPosition() : Eigen::Vector3d::Zero();
  telemetry_[10] = com_des_[0];
  telemetry_[11] = com_des_[2];
  telemetry_[12] = controller_->internal_force_reference[0];
  telemetry_[13] = controller_->measuredInternalForces()[0];
  telemetry_[14] = controller_->predictedInternalForces()[0];
  telemetry_[15] = static_cast<double>(status);
  telemetry_[16] = released_ ? 1.0 : 0.0;
  telemetry_.segment<4>(17) = Eigen::Quaterniond(state_->estimator().gyroOnlyRotation()).coeffs();
  telemetry_.segment<4>(21) = Eigen::Quaterniond(state_->estimator().mocapOnlyRotation()).coeffs();
  telemetry_[25] = static_cast<double>(state_->estimator().status());
  telemetry_.segment<3>(26) = model_->updated() ? model_->comVelocity() : Eigen::Vector3d::Zero();
  telemetry_[29] = statics_force_;
  telemetry_[30] = static_cast<double>(controller_->contactViolations());
  telemetry_[31] = controller_->frictionMargin().size() ? controller_->frictionMargin().minCoeff() : 0.0;
}

}  // namespace wbosc
