// The simulated world and the closed loop (world side; the only part of the project that links
// MuJoCo):
//
//   MuJoCo physics (links, terrain, planarizer) + SEA mechanics (rotor behind the spring, per joint)
//     -> sensors (each with rate, noise, bias, delay; mocap occlusion and dropouts; debounced
//        contact switches)            -> link delay -> robot software (every servo period)
//     -> torque references            -> link delay -> joint torque controllers (DSPs, one per
//        joint, each seeing only its own joint's sensors) -> motor torques -> physics
//
// or, for a robot without springs (SimConfig::direct_drives instead of seas), each joint driven
// directly: the torque reference (after the link delay) -> the motor's current loop (first-order
// lag, torque limit; direct_drive_actuator.hpp) -> the joint torque on the link; no DSP torque
// loop. The drive's reflected rotor inertia and friction are the MuJoCo model's own (joint
// armature, damping, frictionloss in the MJCF). Its motor encoder reads the link (its own noise),
// its torque sensor the applied torque (a current-sensed torque: noise and bias as the SEA's).
//
// Delays are delays of messages (time-stamped queues), not a slower physics step; they are
// resolved to the physics step (1/3000 s by default). Truth is used only for logging.
#pragma once

#include <Eigen/Core>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "wbosc/actuation/joint_torque_controller.hpp"
#include "wbosc/sim/direct_drive_actuator.hpp"
#include "wbosc/sim/series_elastic_actuator.hpp"
#include "wbosc/robot_io.hpp"

struct mjModel_;
struct mjData_;

namespace wbosc::sim {

struct Push {
  double start = 0.0, duration = 0.0;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  // world frame, at the torso's centre of mass (N)
};

struct SensorConfig {
  double joint_rate = 3000, joint_noise = 1e-4, joint_velocity_noise = 5e-3;
  double motor_rate = 3000, motor_noise = 1e-4;
  double torque_noise = 0.3, torque_bias = 0.0;  // spring torque: sampled with the joint encoders
  double imu_rate = 1000, gyro_noise = 0.0052, gyro_bias = 0.00436, gyro_drift = 5e-4, accel_noise = 0.025,
         imu_delay = 0.0;
  double mocap_rate = 480, mocap_delay = 0.005, mocap_noise = 5e-4, occlusion_probability = 0.05,
         dropout_rate = 0.2, dropout_duration = 0.05;
  double contact_rate = 3000, contact_threshold = 20.0, contact_debounce = 0.002;
};

// Faults a real robot sees (world side; the robot software is not told): each has an on switch,
// a start time and a duration (<= 0: to the end of the run). Indices: feet in contact-switch
// order, joints in the model's order.
struct FaultConfig {
  bool mocap_outage = false;  // every LED invisible in every frame (frames still arrive, empty)
  double mocap_outage_start = 0.0, mocap_outage_duration = 0.0;
  bool gyro = false;          // spike: `gyro_value` added to axis `gyro_axis`; saturate: that axis reads `gyro_value`
  double gyro_start = 0.0, gyro_duration = 0.0, gyro_value = 5.0;
  bool gyro_saturate = false;
  int gyro_axis = 0;
  bool contact = false;       // foot `contact_foot`'s switch reads closed (contact_closed) or open
  double contact_start = 0.0, contact_duration = 0.0;
  int contact_foot = 0;
  bool contact_closed = false;
  bool encoder = false;       // joint `encoder_joint`'s link encoder repeats its last reading, velocity 0
  double encoder_start = 0.0, encoder_duration = 0.0;
  int encoder_joint = 0;
  bool torque_limit = false;  // joint `torque_limit_joint`'s motor torque limit (SEA or direct drive) times `torque_limit_scale`
  double torque_limit_start = 0.0, torque_limit_duration = 0.0, torque_limit_scale = 0.5;
  int torque_limit_joint = 0;
};

struct SimConfig {
  std::vector<std::string> joints;     // link joints, in the robot model's order
  std::vector<std::string> leds;       // torso LED sites, in the robot software's pattern order
  std::vector<std::string> feet;       // foot sites (contact switches), in the robot's order
  std::vector<std::string> foot_geoms; // foot contact geoms (truth contact forces)
  // The actuators, one kind for every joint: exactly one of these two is given, one entry per
  // joint in `joints` order (the other empty).
  std::vector<SeaParameters> seas;     // SEA mechanics per joint (rotor behind the spring, DSP torque loop)
  // direct drives per joint (no spring, no DSP: the reference through the current loop's lag and
  // torque limit straight onto the link; direct_drive_actuator.hpp). The drive's rotor inertia and
  // friction are the MuJoCo model's joint armature / damping / frictionloss, not set here.
  std::vector<DirectDriveParameters> direct_drives;
  std::string torso = "torso";
  double servo_period = 1.0 / 1500.0;
  double link_delay = 0.0002;
  double torque_rate = 3000.0;  // Hz, the SEA torque controllers' (direct drives: every physics step)
  // the SEA torque controllers' gains per joint (required with seas; with direct_drives empty,
  // or one per joint and unused)
  std::vector<JointTorqueGains> stance_gains, swing_gains;
  SensorConfig sensors;
  FaultConfig faults;
  std::vector<Push> pushes;
  // The start-up support (the paper's): until support_time (s) the torso is held to its start
  // pose by a spring-damper at its frame origin: force support_stiffness (N/m) times the position
  // error minus support_damping (N·s/m) times the velocity, torque support_rot_stiffness
  // (N·m/rad) times the rotation error's angle-axis minus support_rot_damping (N·m·s/rad) times
  // the angular velocity. The defaults suit Hume (about 20 kg); the explicit physics step bounds
  // them for a light robot (stiffness / mass and rotational stiffness / inertia well below
  // (2 / dt)² for stability).
  double support_time = 0.0;
  double support_stiffness = 20000.0, support_damping = 1000.0;
  double support_rot_stiffness = 2000.0, support_rot_damping = 100.0;
  double fall_height = 0.3;    // m: the run stops as a fall when the torso frame's origin is below this height
  double log_rate = 500.0;
  std::uint64_t seed = 0;
  // bypass the actuator: the torque on the link equals the reference exactly (ideal torque
  // source: no SEA dynamics or DSP, no lag, no torque limit; a torque_limit fault still clamps)
  bool ideal_torque = false;
  bool truth_to_robot = false; // comparison runs: hand the true state to the robot software
};

class Simulation {
 public:
  // Throws std::invalid_argument naming the problem (MuJoCo parse error, unknown name, bad value).
  Simulation(const std::string& world_xml, SimConfig config);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  // MuJoCo layout (links only); rotors start at their link angles and rates (unloaded springs).
  // (Direct drives keep the torque they apply: their current loops are not reset.)
  void setState(const Eigen::VectorXd& qpos, const Eigen::VectorXd& qvel);
  void setRobot(RobotSoftware* robot) { robot_ = robot; }
  // Telemetry the robot software exposes (logged each log period); may be empty.
  // Call before the first run().
  void setTelemetrySource(const double* data, int size) {
    telemetry_ = data;
    telemetry_size_ = size;
    if (size > 0 && log_.size() == kTelemetryChannel) addChannel(kTelemetry, "telemetry", size);
  }

  // Runs for `duration` seconds (logs are appended); stops early if the torso hits the ground
  // (fell()) or the physics diverges (diverged(); the log keeps the rows before the step that
  // diverged; later run() calls return at once).
  void run(double duration);

  // Benchmark reference: the same world stepping with nothing else (no sensors, DSPs, robot
  // software or logging). With `recordMotorTorques(true)` before run(), run() keeps the motor
  // torque of every physics step; runPhysicsReplay() on a second Simulation built from the same
  // model, configuration and start state then steps only the physics (SEAs, MuJoCo, pushes and
  // start-up support) under those torques. The physics is deterministic, so the replay retraces
  // the closed loop's trajectory bit for bit (tested) and the two wall times compare like with
  // like. Returns the wall time in seconds; throws if the record does not fit this world.
  void recordMotorTorques(bool on) { record_torques_ = on; }
  const std::vector<double>& motorTorqueRecord() const { return torque_record_; }
  double runPhysicsReplay(const std::vector<double>& motor_torques);

  double time() const;
  Eigen::VectorXd qpos() const;          // MuJoCo's state (links only)
  Eigen::VectorXd qvel() const;
  Eigen::VectorXd rotorAngles() const;   // SEA rotor angles, joint order (direct drives: the link angles)
  bool directDrive() const { return !dd_.empty(); }
  int numJoints() const { return nj_; }
  bool fell() const { return fell_; }
  // Divergence: MuJoCo reported a bad (non-finite or huge) position, velocity or acceleration
  // (mjWARN_BADQPOS / BADQVEL / BADQACC), or a rotor's state became non-finite or huge. MuJoCo's
  // automatic reset is off: the run stops at the step that diverged instead of restarting from
  // the model's reference pose. divergedTime(): the simulated time at the start of that step
  // (NaN while not diverged).
  bool diverged() const { return diverged_; }
  double divergedTime() const { return diverged_time_; }
  const std::string& divergenceReason() const { return divergence_reason_; }
  // MuJoCo's warning counters (mjData::warning) per warning type, and the text of each type's
  // last occurrence ("" if never seen). The warning callback (mju_user_warning) is routed to the
  // Simulation stepping on the calling thread, so MuJoCo writes no MUJOCO_LOG.TXT for it;
  // physicsMessages() holds the callback's texts (the first 32; physicsMessageCount() counts all).
  std::vector<int> warningCounts() const;
  static std::string warningName(int type);
  std::string warningText(int type) const;
  const std::vector<std::string>& physicsMessages() const { return messages_; }
  int physicsMessageCount() const { return message_count_; }
  void recordWarning(const char* text);  // the callback's entry point
  // Faults injected so far (the time each first applied); see FaultConfig.
  const FaultLog& faultsInjected() const { return injected_; }
  // The robot software's own record of the faults it detected (nullptr without a robot or if it
  // keeps none).
  const FaultLog* robotFaults() const { return robot_ ? robot_->faultLog() : nullptr; }
  const SimConfig& config() const { return cfg_; }
  const mjModel_* model() const { return m_; }

  struct Timing {
    double wall = 0, physics = 0, robot = 0, logging = 0, sim_time = 0;
  };
  const Timing& timing() const { return timing_; }

  // Logs: one row per log period; see channelNames() for the columns of each channel.
  struct Channel {
    std::string name;
    int width;
    std::vector<double> data;
  };
  const std::vector<Channel>& log() const { return log_; }

 private:
  // The log's channels by name, in their order (addChannel checks each index; the robot's telemetry
  // comes after the world's own channels)
  enum LogChannel : int {
    kTime, kBasePosition, kBaseQuaternion, kBaseVelocity, kBaseAngularVelocity, kComPosition, kComVelocity,
    kFootPosition, kFootForce, kJointPosition, kMotorPosition, kSpringTorque, kTorqueCommand,
    kTorqueReferenceAtJoint, kMotorTorque, kPushForce, kGyroMeasured, kGyroTrue, kMocapVisibleLeds,
    kContactSwitch, kQpos, kFaultsActive, kTelemetry
  };
  static constexpr std::size_t kTelemetryChannel = kTelemetry;
  template <typename T>
  struct DelayQueue {  // fixed capacity, time-ordered
    static constexpr int kCapacity = 64;
    std::array<T, kCapacity> items{};
    std::array<double, kCapacity> due{};
    int head = 0, size = 0;
    bool push(double t_due, const T& v) {
      if (size == kCapacity) return false;
      const int i = (head + size) % kCapacity;
      items[i] = v;
      due[i] = t_due;
      ++size;
      return true;
    }
    bool pop(double t, T& out) {  // latest item due by t
      bool any = false;
      while (size > 0 && due[head] <= t + 1e-12) {
        out = items[head];
        head = (head + 1) % kCapacity;
        --size;
        any = true;
      }
      return any;
    }
  };
  struct JointMsg { double stamp; JointVector q, dq, qm, dqm, tau; };
  struct ImuMsg { double stamp; Eigen::Vector3d gyro, accel; };
  struct MocapMsg { double stamp; int n; std::array<Eigen::Vector3d, kMaxLeds> led; std::array<bool, kMaxLeds> visible; };
  struct ContactMsg { std::array<bool, kMaxContacts> contact; };
  struct CommandMsg { JointVector torque; std::array<bool, kMaxJoints> swing; };

  void stepOnce();
  void stepPhysics();  // SEA springs -> MuJoCo step -> rotors (the world's physics, also physics-only)
  void applyExternalWrenches(double t);  // pushes and the start-up support on the torso
  void sampleSensors(double t);
  void deliver(double t);
  void logRow(double t);
  double gauss(double std);  // std · N(0, 1) from the world's generator
  void addChannel(LogChannel channel, const std::string& name, int width);
  void checkDivergence(double t_step);  // after each physics step
  unsigned activeFaults(double t);      // bit k: Fault k active at t (recorded when first active)

  SimConfig cfg_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  RobotSoftware* robot_ = nullptr;
  int nj_ = 0, torso_ = -1, imu_gyro_adr_ = -1, imu_accel_adr_ = -1;
  std::vector<int> qadr_, dadr_, led_site_, foot_site_, foot_geom_, touch_adr_;
  std::vector<SeriesElasticActuator> sea_;  // with seas (else empty)
  std::vector<DirectDriveActuator> dd_;     // with direct_drives (else empty)
  std::vector<JointTorqueController> dsp_;
  // world-side state of sensors and links
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  DelayQueue<JointMsg> joint_q_;
  DelayQueue<ImuMsg> imu_q_;
  DelayQueue<MocapMsg> mocap_q_;
  DelayQueue<ContactMsg> contact_q_;
  DelayQueue<CommandMsg> command_q_;
  JointVector dsp_tau_sensor_, dsp_motor_vel_, dsp_link_vel_, motor_cmd_;
  Eigen::VectorXd truth_q_, truth_v_;
  CommandMsg dsp_command_;
  Eigen::Vector3d gyro_bias_ = Eigen::Vector3d::Zero();
  std::array<bool, kMaxContacts> contact_state_{};
  std::array<double, kMaxContacts> contact_pending_since_{};
  double next_dsp_ = 0, next_joint_ = 0, next_imu_ = 0, next_mocap_ = 0, next_contact_ = 0, next_servo_ = 0, next_log_ = 0;
  double dropout_until_ = -1.0;
  SensorReadings readings_;
  RobotCommand command_;
  Eigen::Vector3d support_p_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d support_R_ = Eigen::Matrix3d::Identity();
  const double* telemetry_ = nullptr;
  int telemetry_size_ = 0;
  bool fell_ = false;
  bool diverged_ = false;
  double diverged_time_ = std::nan("");
  std::string divergence_reason_;
  std::vector<std::string> messages_;
  int message_count_ = 0;
  FaultLog injected_;
  unsigned faults_active_ = 0, faults_seen_ = 0;
  double frozen_q_ = 0.0;
  bool encoder_held_ = false;
  bool record_torques_ = false;
  std::vector<double> torque_record_;  // nj per physics step, when recording
  Timing timing_;
  std::vector<Channel> log_;
};

}  // namespace wbosc::sim
