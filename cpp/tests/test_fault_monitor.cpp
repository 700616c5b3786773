// FaultMonitor's frozen-encoder test with and without series springs (FaultMonitorOptions::
// series_elastic): the same readings, a link encoder repeating while the motor encoder moves and
// the measured torque changes, judged across the spring (Hume's) or across a rigid transmission.
#include <cmath>

#include "check.hpp"
#include "wbosc/behavior/fault_monitor.hpp"

namespace {

using wbosc::FaultMonitor;
using wbosc::FaultMonitorOptions;
using wbosc::JointVector;
using wbosc::SensorReadings;

constexpr int kJoints = 6;

SensorReadings readings(double stamp) {
  SensorReadings in;
  in.joint_stamp = stamp;
  in.joint_position = JointVector::Constant(kJoints, 0.3);
  in.joint_velocity = JointVector::Zero(kJoints);
  in.motor_position = JointVector::Constant(kJoints, 0.3);
  in.motor_velocity = JointVector::Zero(kJoints);
  in.spring_torque = JointVector::Zero(kJoints);
  return in;
}

struct Outcome {
  bool flagged = false;
  double clean_q = NAN, clean_dq = NAN;  // the last tick's clean link angle and rate
  double motor_q = NAN, motor_dq = NAN;  // ... and the motor encoder's reading then
};

// Joint 2's link encoder repeats 0.3 rad while its motor encoder ramps by `motor_travel` rad and
// its measured torque by `torque_change` N m over 10 samples (the other joints stay put).
Outcome run(const FaultMonitorOptions& options, double motor_travel, double torque_change) {
  FaultMonitor monitor;
  monitor.configure(kJoints, options);
  const std::array<bool, wbosc::kMaxContacts> expected{true, true, false, false};
  std::array<double, wbosc::kMaxContacts> clearance{};
  const JointVector tau_cmd = JointVector::Zero(kJoints);
  SensorReadings clean;
  Outcome out;
  for (int k = 0; k <= 10; ++k) {
    SensorReadings in = readings(1e-3 * (k + 1));
    in.motor_position[2] = 0.3 + motor_travel * k / 10.0;
    in.motor_velocity[2] = motor_travel / 10.0 / 1e-3;
    in.spring_torque[2] = torque_change * k / 10.0;
    monitor.check(in.joint_stamp, in, expected, clearance, -1.0, tau_cmd, false, clean);
    if (k == 10) {
      out.clean_q = clean.joint_position[2];
      out.clean_dq = clean.joint_velocity[2];
      out.motor_q = in.motor_position[2];
      out.motor_dq = in.motor_velocity[2];
    }
  }
  out.flagged = (monitor.flags() >> static_cast<int>(wbosc::Fault::kEncoderFrozen)) & 1u;
  return out;
}

}  // namespace

int main() {
  FaultMonitorOptions sea;  // the defaults: series elastic, Hume's stiffness (joint 2: 455 N m/rad)
  CHECK(sea.series_elastic);
  FaultMonitorOptions rigid;
  rigid.series_elastic = false;

  // 0.02 rad of motor travel with 20 N m more spring torque: across Hume's spring that is
  // deflection (20 / (0.8 · 455) = 0.055 rad explains it), no fault; across a rigid transmission
  // the link must have moved with the motor: the repeating link encoder is frozen
  CHECK(!run(sea, 0.02, 20.0).flagged);
  const Outcome r = run(rigid, 0.02, 20.0);
  CHECK(r.flagged);
  // the substitutes: the motor encoder's own angle and velocity (no deflection subtracted)
  CHECK(r.clean_q == r.motor_q);
  CHECK(r.clean_dq == r.motor_dq);
  CHECK_NEAR(r.clean_q, 0.32, 1e-12);

  // with the torque unchanged both flag it; the spring's substitute subtracts the deflection
  const Outcome s = run(sea, 0.02, 0.0);
  CHECK(s.flagged);
  CHECK_NEAR(s.clean_q, 0.32, 1e-12);  // zero torque: no deflection

  // motor noise within encoder_slip is no fault in either
  CHECK(!run(sea, 0.005, 0.0).flagged);
  CHECK(!run(rigid, 0.005, 0.0).flagged);

  // a link encoder that moves is never frozen, springs or not
  {
    FaultMonitor monitor;
    monitor.configure(kJoints, rigid);
    const std::array<bool, wbosc::kMaxContacts> expected{true, true, false, false};
    std::array<double, wbosc::kMaxContacts> clearance{};
    SensorReadings clean;
    for (int k = 0; k <= 10; ++k) {
      SensorReadings in = readings(1e-3 * (k + 1));
      in.joint_position[2] = in.motor_position[2] = 0.3 + 0.005 * k;
      monitor.check(in.joint_stamp, in, expected, clearance, -1.0, JointVector::Zero(kJoints), false, clean);
    }
    CHECK(monitor.flags() == 0u);
  }
  TEST_MAIN_END();
}
