// What crosses the wire between the world and the robot software (design: two sides of the wire).
//
// SensorReadings holds only what sensors report, as the robot side last received it; it has no
// field that could carry simulator truth. RobotCommand is what the central controller sends to
// the joint-level torque controllers.
#pragma once

#include <Eigen/Core>

#include <array>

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
  JointVector spring_torque;        // spring deflection times stiffness (N·m)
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
  // convention) before each tick. Robot software ignores it unless told to use it.
  virtual void provideTruth(const Eigen::VectorXd& /*q*/, const Eigen::VectorXd& /*v*/) noexcept {}
};

}  // namespace wbosc
