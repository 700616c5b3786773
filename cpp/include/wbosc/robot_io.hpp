// What crosses the wire between the world and the robot software (design: two sides of the wire).
//
// SensorReadings holds only what sensors report, as the robot side last received it; it has no
// field that could carry simulator truth. RobotCommand is what the central controller sends to
// the joint-level torque controllers.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstddef>

namespace wbosc {

constexpr int kMaxJoints = 16;
constexpr int kMaxLeds = 12;
constexpr int kMaxContacts = 4;
using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxJoints, 1>;

struct SensorReadings {
  // joint-level (DSP) sensors, one sample
  double joint_stamp = -1.0;        // time the sample was taken (s)
  JointVector joint_position;       // link-side encoders (rad)
  JointVector joint_velocity;       // link-side velocity from the DSP (rad/s)
  JointVector motor_position;       // motor-side encoders, at the joint (rad)
  JointVector motor_velocity;
  JointVector spring_torque;        // spring deflection times stiffness (N·m); direct drives: the current-sensed joint torque
  // IMU, in its own frame
  double imu_stamp = -1.0;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // rad/s
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // m/s² (specific force)
  // motion capture: torso LEDs in the world frame
  double mocap_stamp = -1.0;        // time the frame was captured
  bool mocap_fresh = false;         // a new frame arrived since the previous servo tick
  int num_leds = 0;
  std::array<Eigen::Vector3d, kMaxLeds> led{};
  std::array<bool, kMaxLeds> led_visible{};
  // foot contact switches
  int num_contacts = 0;
  std::array<bool, kMaxContacts> contact{};
};

// Faults, in one vocabulary for both sides of the wire: the world injects them (sim::FaultConfig),
// the robot software reports the ones it detects (RobotSoftware::faultLog). `index` names the
// foot (contact order) or joint (model order) where that applies, else -1.
enum class Fault : int {
  kMocapOutage = 0,      // no usable motion-capture frame for longer than a bound
  kGyroSpike = 1,        // a gyro sample jumps further than the torso can accelerate
  kGyroSaturation = 2,   // a gyro axis at its full-scale range
  kContactStuckOpen = 3,
  kContactStuckClosed = 4,
  kEncoderFrozen = 5,    // a link encoder stuck while the motor encoder moves across the spring
  kTorqueLimit = 6,      // world: a motor's torque limit reduced
  kSafeState = 7,        // robot: it gave up and damps its joints
  kTorqueTracking = 8,   // robot: a joint's spring torque persistently misses its command
  kCount = 9
};

inline const char* faultName(Fault f) noexcept {
  switch (f) {
    case Fault::kMocapOutage: return "mocap_outage";
    case Fault::kGyroSpike: return "gyro_spike";
    case Fault::kGyroSaturation: return "gyro_saturation";
    case Fault::kContactStuckOpen: return "contact_stuck_open";
    case Fault::kContactStuckClosed: return "contact_stuck_closed";
    case Fault::kEncoderFrozen: return "encoder_frozen";
    case Fault::kTorqueLimit: return "torque_limit";
    case Fault::kSafeState: return "safe_state";
    case Fault::kTorqueTracking: return "torque_tracking";
    default: return "unknown";
  }
}

struct FaultEvent {
  Fault fault = Fault::kCount;
  int index = -1;
  double time = 0.0;
};

// Fixed-capacity record of fault events (real-time safe: no allocation; events beyond the
// capacity are counted, not stored).
class FaultLog {
 public:
  static constexpr int kCapacity = 64;
  void add(Fault f, int index, double time) noexcept {
    ++total_;
    if (size_ < kCapacity) events_[static_cast<std::size_t>(size_++)] = {f, index, time};
  }
  int size() const noexcept { return size_; }
  int total() const noexcept { return total_; }
  const FaultEvent& operator[](int i) const noexcept { return events_[static_cast<std::size_t>(i)]; }
  void clear() noexcept { size_ = total_ = 0; }

 private:
  std::array<FaultEvent, kCapacity> events_{};
  int size_ = 0, total_ = 0;
};

struct RobotCommand {
  JointVector torque;                          // joint torque references (N·m)
  std::array<bool, kMaxJoints> swing_leg{};    // gain schedule: integral gain on for swing-leg joints
};

// The robot software, as the world sees it: called once per servo period with the readings
// delivered so far; must be real-time safe.
class RobotSoftware {
 public:
  virtual ~RobotSoftware() = default;
  virtual void tick(double time, const SensorReadings& readings, RobotCommand& command) noexcept = 0;
  // Comparison runs only (`--state truth`): the world hands over its true state (Pinocchio
  // convention, the joints as one position each: q = [base position, quaternion xyzw, joint
  // positions], see StateSource::provideTruth) before each tick. Robot software ignores it unless told to use it.
  virtual void provideTruth(const Eigen::VectorXd& /*q*/, const Eigen::VectorXd& /*v*/) noexcept {}
  // The faults this software detected so far (with the time it detected each); nullptr if it
  // does not monitor for faults.
  virtual const FaultLog* faultLog() const noexcept { return nullptr; }
};

}  // namespace wbosc
