// FaultMonitor: the robot software's checks of its own sensors and actuators (robot side; reads
// SensorReadings and what the behaviour knows of its phase and kinematics, never the world).
// Each servo tick it checks the readings, records every fault it detects (FaultLog: which fault,
// which foot or joint, when), and writes the readings the estimator and state machine should use
// instead (faulty samples replaced); for faults it cannot work around it latches the safe state
// (joint damping only). Real-time safe: fixed-size state, no allocation, no exceptions.
//
//   mocap outage    no usable frame for `mocap_stale_time` (the estimator's last used frame is
//                   that old): recorded; the estimator propagates on the gyro and the robot keeps
//                   going; with `mocap_timeout` > 0 an outage longer than that -> safe state.
//   gyro            a sample at `gyro_range` (full scale: saturated) or one more than `gyro_jump`
//                   away from the last accepted sample (no torso accelerates like that within a
//                   millisecond: a spike) is rejected and the last accepted sample held in its
//                   place, until a sample within `gyro_jump` of it arrives; rejected for longer
//                   than `gyro_reject_max` -> safe state.
//   contact switch  open while the phase has the foot on the ground and the kinematics put it
//                   within `contact_height` of the ground (stuck open), or closed while the phase
//                   has it swinging and the kinematics put it higher than that (stuck closed), for
//                   `contact_time`: the switch is distrusted from then on and replaced by the
//                   phase (stance) and the kinematics (swing foot within `touch_height`).
//   link encoder    the reading repeats bit for bit while the motor encoder moved more than the
//                   spring's deflection change (spring torque / stiffness) explains, by
//                   `encoder_slip`: the link moved and the encoder did not. From then on the link
//                   angle is the motor angle minus the deflection (τ_s / k), the link velocity its
//                   low-passed derivative. Without springs (`series_elastic` false: direct drives,
//                   the motor encoder reads the link through a rigid transmission) the test is the
//                   motor encoder moving by more than `encoder_slip` alone, and the substitutes
//                   are the motor encoder's angle and velocity themselves (no stiffness used).
//   torque limit    not observable as such: the measured joint torque (spring torque; a direct
//                   drive's current-sensed torque) missing the commanded torque by more than
//                   `torque_error` for `torque_error_time` is recorded (torque_tracking); the
//                   robot carries on (nothing it could redistribute: one stance leg, point foot).
//   balance lost    the estimated torso tilt beyond `tilt_limit` (any cause) -> safe state.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "wbosc/robot_io.hpp"

namespace wbosc {

struct FaultMonitorOptions {
  bool enabled = true;
  double mocap_stale_time = 0.12;   // s since the last used frame's capture
  double mocap_timeout = 0.0;       // s; > 0: an outage longer than this -> safe state
  double gyro_range = 34.9;         // rad/s: the gyro's full scale (2000 deg/s)
  double gyro_jump = 1.5;           // rad/s from the last accepted sample
  double gyro_reject_max = 0.25;    // s
  double contact_time = 0.04;       // s
  double contact_height = 0.02;     // m
  double touch_height = 0.004;      // m
  // rad. A stance knee moves only about ±0.04 rad in a step: at 0.03 rad a knee frozen in its
  // stance went unflagged until its next swing, and the robot, stepping on the frozen angle for
  // 0.4 s, fell in 19 of 21 runs (0.01: none of 24). The bound holds no false alarm: a link at rest
  // with its stiffness within 20 % of k moves its motor by at most Δτ_s/(0.8 k), and sensor noise
  // (0.1 mrad, 0.3 N m / 0.8 k ≈ 1 mrad) is 10x below 0.01 rad.
  double encoder_slip = 0.01;
  // s: low-pass of the substitute link rate. The differentiated spring torque is noisy (0.3 N m at
  // 3 kHz: ~3 rad/s raw); RMS error against the true link rate, knees and hips, seed 3: 0.15-0.19
  // rad/s at 5 ms, 0.15-0.24 at 10 ms, 0.23-0.38 at 20 ms; but at 5 ms the swing leg's damping
  // amplifies the high-frequency part: frozen right knee with encoder_slip 0.01, 10 of 16 runs
  // survived at 5 ms, 24 of 24 at 10 ms (docs/world.md, "Faults").
  double encoder_velocity_filter = 0.01;
  // true: series elastic actuators (the encoder test reasons across the spring); false: rigid
  // transmissions (direct drives), the motor encoder is a second link encoder and
  // spring_stiffness / stiffness_margin are not used
  bool series_elastic = true;
  // N m/rad per joint (model order), the robot's knowledge of its springs; empty: Hume's
  // (FaultMonitor::configure: 440, 450, 455, 440, 360, 415; 400 beyond six joints)
  Eigen::VectorXd spring_stiffness;
  double stiffness_margin = 0.8;    // the encoder test uses this fraction of the stiffness (conservative)
  double torque_error = 20.0;       // N m (Hume's scale: a light robot needs a smaller one)
  double torque_error_time = 0.05;  // s
  double safe_damping = 3.0;        // N m s/rad at every joint in the safe state
  double tilt_limit = 0.35;         // rad: estimated torso tilt beyond this -> safe state (0: off)
};

class FaultMonitor {
 public:
  FaultMonitor() {
    wrong_since_.fill(-1.0);
    err_since_.fill(-1.0);
    last_sub_stamp_.fill(-1.0);
  }

  void configure(int joints, const FaultMonitorOptions& options) {
    opt_ = options;
    nj_ = std::min(joints, kMaxJoints);
    if (opt_.spring_stiffness.size() != nj_) {
      static const double hume[6] = {440.0, 450.0, 455.0, 440.0, 360.0, 415.0};
      k_ = JointVector::Constant(nj_, 400.0);
      for (int j = 0; j < std::min(nj_, 6); ++j) k_[j] = hume[j];
    } else {
      k_ = opt_.spring_stiffness;
    }
  }

  // `expected[c]`: the phase has foot c on the ground; `clearance[c]`: its height above the ground
  // from the last model update (NaN: unknown); `last_frame_stamp`: capture time of the estimator's
  // last used mocap frame (< 0: none yet); `tau_cmd`: the torque commanded last tick; `armed`: the
  // robot is released (contact and tracking checks only then). Writes the readings to use to `clean`.
  void check(double time, const SensorReadings& in, const std::array<bool, kMaxContacts>& expected,
             const std::array<double, kMaxContacts>& clearance, double last_frame_stamp, const JointVector& tau_cmd,
             bool armed, SensorReadings& clean) noexcept {
    clean = in;
    if (!opt_.enabled || safe_) return;  // in the safe state nothing is trusted or acted on any more
    checkMocap(time, last_frame_stamp, armed);
    checkGyro(time, in, clean);
    checkContacts(time, in, expected, clearance, armed, clean);
    checkEncoders(time, in, clean);
    checkTracking(time, in, tau_cmd, armed);
  }

  // The safe state's command: damping at every joint, no integral action anywhere.
  void safeCommand(const SensorReadings& clean, int joints, RobotCommand& out) const noexcept {
    out.torque.setZero(joints);
    for (auto& s : out.swing_leg) s = false;
    if (clean.joint_velocity.size() != joints) return;
    for (int j = 0; j < joints; ++j) {
      const double dq = clean.joint_velocity[j];
      out.torque[j] = std::isfinite(dq) ? -opt_.safe_damping * dq : 0.0;
    }
  }

  // why the robot gave up (the safe-state event's index)
  enum SafeReason : int { kGyroFailed = 0, kMocapTimeout = 1, kBadTorque = 2, kTilt = 3 };
  void enterSafe(double time, SafeReason why) noexcept {
    if (safe_) return;
    safe_ = true;
    log_.add(Fault::kSafeState, why, time);
  }
  // The estimated torso tilt (angle of its z axis from vertical) beyond `tilt_limit`: balance is
  // lost; damping the joints beats flailing them.
  void checkTilt(double time, const Eigen::Matrix3d& R, bool armed) noexcept {
    if (!opt_.enabled || !armed || opt_.tilt_limit <= 0.0) return;
    const double c = std::clamp(R(2, 2), -1.0, 1.0);
    if (!std::isfinite(R(2, 2)) || std::acos(c) > opt_.tilt_limit) enterSafe(time, kTilt);
  }

  bool safe() const noexcept { return safe_; }
  // bit k: fault k currently detected (mocap and gyro while they last; switches, encoders,
  // tracking latched; the safe state)
  unsigned flags() const noexcept {
    unsigned f = 0;
    auto set = [&](Fault k, bool on) { if (on) f |= 1u << static_cast<int>(k); };
    set(Fault::kMocapOutage, mocap_stale_);
    set(Fault::kGyroSpike, rejecting_ && reject_kind_ == Fault::kGyroSpike);
    set(Fault::kGyroSaturation, rejecting_ && reject_kind_ == Fault::kGyroSaturation);
    for (int c = 0; c < kMaxContacts; ++c) {
      set(Fault::kContactStuckOpen, stuck_[static_cast<std::size_t>(c)] && !stuck_closed_[static_cast<std::size_t>(c)]);
      set(Fault::kContactStuckClosed, stuck_[static_cast<std::size_t>(c)] && stuck_closed_[static_cast<std::size_t>(c)]);
    }
    for (int j = 0; j < nj_; ++j) {
      set(Fault::kEncoderFrozen, frozen_[static_cast<std::size_t>(j)]);
      set(Fault::kTorqueTracking, tracking_[static_cast<std::size_t>(j)]);
    }
    set(Fault::kSafeState, safe_);
    return f;
  }
  const FaultLog& log() const noexcept { return log_; }

 private:
  void checkMocap(double time, double last_frame_stamp, bool armed) noexcept {
    const bool stale = armed && last_frame_stamp >= 0.0 && time - last_frame_stamp > opt_.mocap_stale_time;
    if (stale && !mocap_stale_) log_.add(Fault::kMocapOutage, -1, time);
    mocap_stale_ = stale;
    if (stale && opt_.mocap_timeout > 0.0 && time - last_frame_stamp > opt_.mocap_timeout) enterSafe(time, kMocapTimeout);
  }

  void checkGyro(double time, const SensorReadings& in, SensorReadings& clean) noexcept {
    if (in.imu_stamp >= 0.0 && in.imu_stamp > last_imu_stamp_) {
      last_imu_stamp_ = in.imu_stamp;
      const Eigen::Vector3d g = in.gyro;
      int axis = 0;
      const bool saturated = !g.allFinite() || g.cwiseAbs().maxCoeff(&axis) >= 0.98 * opt_.gyro_range;
      bool jump = false;
      if (!saturated && have_good_) jump = (g - good_).cwiseAbs().maxCoeff(&axis) > opt_.gyro_jump;
      if (saturated || jump) {
        if (!rejecting_) {
          rejecting_ = true;
          reject_since_ = time;
          reject_kind_ = saturated ? Fault::kGyroSaturation : Fault::kGyroSpike;
          log_.add(reject_kind_, axis, time);
        }
      } else {
        rejecting_ = false;
        good_ = g;
        have_good_ = true;
      }
    }
    if (rejecting_) {
      clean.gyro = have_good_ ? good_ : Eigen::Vector3d::Zero();
      if (time - reject_since_ > opt_.gyro_reject_max) enterSafe(time, kGyroFailed);
    }
  }

  void checkContacts(double time, const SensorReadings& in, const std::array<bool, kMaxContacts>& expected,
                     const std::array<double, kMaxContacts>& clearance, bool armed, SensorReadings& clean) noexcept {
    for (int c = 0; c < std::min(in.num_contacts, kMaxContacts); ++c) {
      const std::size_t i = static_cast<std::size_t>(c);
      if (!stuck_[i] && armed) {
        const bool sw = in.contact[i];
        const bool open_wrong = expected[i] && !sw && clearance[i] < opt_.contact_height;
        const bool closed_wrong = !expected[i] && sw && clearance[i] > opt_.contact_height;
        if (open_wrong || closed_wrong) {
          if (wrong_since_[i] < 0.0 || wrong_closed_[i] != closed_wrong) {
            wrong_since_[i] = time;
            wrong_closed_[i] = closed_wrong;
          } else if (time - wrong_since_[i] >= opt_.contact_time) {
            stuck_[i] = true;
            stuck_closed_[i] = closed_wrong;
            log_.add(closed_wrong ? Fault::kContactStuckClosed : Fault::kContactStuckOpen, c, time);
          }
        } else {
          wrong_since_[i] = -1.0;
        }
      }
      // a distrusted switch: the phase for a stance foot, the kinematics for a swinging one
      if (stuck_[i]) clean.contact[i] = expected[i] || clearance[i] < opt_.touch_height;
    }
  }

  void checkEncoders(double time, const SensorReadings& in, SensorReadings& clean) noexcept {
    if (in.joint_position.size() != nj_ || in.motor_position.size() != nj_ || in.spring_torque.size() != nj_ ||
        in.motor_velocity.size() != nj_)
      return;
    const bool fresh = in.joint_stamp > last_joint_stamp_;
    if (fresh) last_joint_stamp_ = in.joint_stamp;
    for (int j = 0; j < nj_; ++j) {
      const std::size_t i = static_cast<std::size_t>(j);
      if (!frozen_[i] && fresh) {
        const double q = in.joint_position[j], qm = in.motor_position[j], tau = in.spring_torque[j];
        if (!have_joint_ || q != last_q_[i]) {
          last_q_[i] = q;
          qm_at_[i] = qm;
          tau_at_[i] = tau;
        } else {
          // (rigid: the motor moved as the link did)
          const double moved = opt_.series_elastic
                                   ? std::abs(qm - qm_at_[i]) - std::abs(tau - tau_at_[i]) / (opt_.stiffness_margin * k_[j])
                                   : std::abs(qm - qm_at_[i]);
          if (moved > opt_.encoder_slip) {
            frozen_[i] = true;
            log_.add(Fault::kEncoderFrozen, j, time);
          }
        }
      }
      if (frozen_[i] && !opt_.series_elastic) {
        // a rigid transmission: the motor encoder is the link's
        clean.joint_position[j] = in.motor_position[j];
        clean.joint_velocity[j] = in.motor_velocity[j];
      } else if (frozen_[i]) {
        // across the spring: link = motor - deflection; its rate differentiated and low-passed
        // (the motor's own rate differs from the link's by the deflection rate, several rad/s
        // when a stance torque builds up)
        const double q = in.motor_position[j] - in.spring_torque[j] / k_[j];
        if (fresh) {
          const double dt = last_sub_stamp_[i] >= 0.0 ? in.joint_stamp - last_sub_stamp_[i] : 0.0;
          if (dt > 0.0) {
            const double a = dt / (opt_.encoder_velocity_filter + dt);
            sub_dq_[i] += a * ((q - sub_q_[i]) / dt - sub_dq_[i]);
          } else {
            sub_dq_[i] = in.motor_velocity[j];
          }
          sub_q_[i] = q;
          last_sub_stamp_[i] = in.joint_stamp;
        }
        clean.joint_position[j] = q;
        clean.joint_velocity[j] = sub_dq_[i];
      }
    }
    if (fresh) have_joint_ = true;
  }

  void checkTracking(double time, const SensorReadings& in, const JointVector& tau_cmd, bool armed) noexcept {
    if (!armed || safe_ || tau_cmd.size() != nj_ || in.spring_torque.size() != nj_) return;
    for (int j = 0; j < nj_; ++j) {
      const std::size_t i = static_cast<std::size_t>(j);
      if (tracking_[i]) continue;
      const double err = std::abs(tau_cmd[j] - in.spring_torque[j]);
      if (!(err > opt_.torque_error)) {
        err_since_[i] = -1.0;
      } else if (err_since_[i] < 0.0) {
        err_since_[i] = time;
      } else if (time - err_since_[i] >= opt_.torque_error_time) {
        tracking_[i] = true;
        log_.add(Fault::kTorqueTracking, j, time);
      }
    }
  }

  FaultMonitorOptions opt_;
  int nj_ = 0;
  JointVector k_;
  FaultLog log_;
  bool safe_ = false;
  // mocap
  bool mocap_stale_ = false;
  // gyro
  Eigen::Vector3d good_ = Eigen::Vector3d::Zero();
  bool have_good_ = false, rejecting_ = false;
  Fault reject_kind_ = Fault::kGyroSpike;
  double reject_since_ = -1.0, last_imu_stamp_ = -1.0;
  // contact switches
  std::array<double, kMaxContacts> wrong_since_{};
  std::array<bool, kMaxContacts> wrong_closed_{}, stuck_{}, stuck_closed_{};
  // link encoders
  double last_joint_stamp_ = -1.0;
  bool have_joint_ = false;
  std::array<double, kMaxJoints> last_q_{}, qm_at_{}, tau_at_{};
  std::array<bool, kMaxJoints> frozen_{};
  std::array<double, kMaxJoints> sub_q_{}, sub_dq_{}, last_sub_stamp_{};
  // torque tracking
  std::array<double, kMaxJoints> err_since_{};
  std::array<bool, kMaxJoints> tracking_{};
};

}  // namespace wbosc
