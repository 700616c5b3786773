// The simulated world and the closed loop (world side; the only part of the project that links
// MuJoCo):
//
//   MuJoCo physics (links, terrain, planarizer) + SEA mechanics (rotor behind the spring, per joint)
//     -> sensors (each with rate, noise, bias, delay; mocap occlusion and dropouts; debounced
//        contact switches)            -> link delay -> robot software (every servo period)
//     -> torque references            -> link delay -> joint torque controllers (DSPs, one per
//        joint, each seeing only its own joint's sensors) -> motor torques -> physics
//
// Delays are delays of messages (time-stamped queues), not a slower physics step; they are
// resolved to the physics step (1/3000 s by default). Truth is used only for logging.
#pragma once

#include <Eigen/Core>

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "wbosc/actuation/joint_torque_controller.hpp"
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

struct SimConfig {
  std::vector<std::string> joints;     // link joints, in the robot model's order
  std::vector<std::string> leds;       // torso LED sites, in the robot software's pattern order
  std::vector<std::string> feet;       // foot sites (contact switches), in the robot's order
  std::vector<std::string> foot_geoms; // foot contact geoms (truth contact forces)
  std::vector<SeaParameters> seas;     // SEA mechanics per joint, in `joints` order
  std::string torso = "torso";
  double servo_period = 1.0 / 1500.0;
  double link_delay = 0.0002;
  double torque_rate = 3000.0;
  std::vector<JointTorqueGains> stance_gains, swing_gains;
  SensorConfig sensors;
  std::vector<Push> pushes;
  double support_time = 0.0;   // the torso is held to its start pose until then (the paper's support)
  double log_rate = 500.0;
  std::uint64_t seed = 0;
  bool ideal_torque = false;   // bypass the SEA: the motor torque equals the reference (ideal torque source)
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
  void setState(const Eigen::VectorXd& qpos, const Eigen::VectorXd& qvel);
  void setRobot(RobotSoftware* robot) { robot_ = robot; }
  // Telemetry the robot software exposes (logged each log period); may be empty.
  // Call before the first run().
  void setTelemetrySource(const double* data, int size) {
    telemetry_ = data;
    telemetry_size_ = size;
    if (size > 0 && log_.size() == 21) addChannel("telemetry", size);
  }

  // Runs for `duration` seconds (logs are appended); stops early if the torso hits the ground.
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
  Eigen::VectorXd rotorAngles() const;   // SEA rotor angles, joint order
  int numJoints() const { return nj_; }
  bool fell() const { return fell_; }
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
  void addChannel(const std::string& name, int width);

  SimConfig cfg_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  RobotSoftware* robot_ = nullptr;
  int nj_ = 0, torso_ = -1, imu_gyro_adr_ = -1, imu_accel_adr_ = -1;
  std::vector<int> qadr_, dadr_, led_site_, foot_site_, foot_geom_, touch_adr_;
  std::vector<SeriesElasticActuator> sea_;
  std::vector<JointTorqueController> dsp_;
  // world-side state of sensors and links
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  DelayQueue<JointMsg> joint_q_;
  DelayQueue<ImuMsg> imu_q_;
  DelayQueue<MocapMsg> mocap_q_;
  DelayQueue<ContactMsg> contact_q_;
  DelayQueue<CommandMsg> command_q_;
  JointVector dsp_tau_sensor_, dsp_motor_vel_, motor_cmd_;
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
  bool record_torques_ = false;
  std::vector<double> torque_record_;  // nj per physics step, when recording
  Timing timing_;
  std::vector<Channel> log_;
};

}  // namespace wbosc::sim
