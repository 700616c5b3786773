// RobotModel::update allocates nothing after construction (real-time contract).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "alloc_counter.hpp"
#include "check.hpp"
#include "wbosc/behavior/fault_monitor.hpp"
#include "wbosc/control/qp_controller.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/estimation/state_estimator.hpp"
#include "wbosc/locomotion/walking_behavior.hpp"
#include "wbosc/model/robot_model.hpp"

int main() {
  // The counter itself must see allocations, or a zero below would prove nothing.
  {
    alloc_counter::Scope scope;
    std::vector<double>* v = new std::vector<double>(100);
    delete v;
    Eigen::MatrixXd* m = new Eigen::MatrixXd(7, 7);
    delete m;
    CHECK(scope.allocations() >= 3);
  }

  wbosc::RobotModelOptions opt;
  opt.tracked_frames = {"lfoot", "rfoot", "torso", "imu"};
  opt.armature = Eigen::VectorXd::Constant(6, 0.1);
  wbosc::RobotModel model(std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf", opt);
  Eigen::VectorXd q = model.neutralConfiguration();
  Eigen::VectorXd v = Eigen::VectorXd::Zero(model.nv());
  q[2] = 0.9;
  CHECK(model.update(q, v) == wbosc::Status::kOk);  // first update outside the counted scope

  Eigen::VectorXd q_bad = q;
  q_bad[8] = std::nan("");
  long allocations = -1;
  {
    alloc_counter::Scope scope;
    for (int k = 0; k < 100; ++k) {
      q[7 + k % 6] = 0.01 * k;
      v[k % model.nv()] = 0.1 * k;
      (void)model.update(q, v);
    }
    (void)model.update(q_bad, v);  // the error path must not allocate either
    allocations = scope.allocations();
  }
  std::printf("allocations in 101 updates: %ld\n", allocations);
  CHECK(allocations == 0);

  // ---- the WBOSC tick: dual support with internal forces (user reference with feedback, and
  // the statics method, and the contact-force QP of method 2 with its fallback), single support
  // with the paper's task set, and the error path.
  using wbosc::TaskSpec;
  using wbosc::TaskType;
  std::vector<TaskSpec> dual_tasks = {{"com", TaskType::kCom, "", {2}, 0},
                                      {"body", TaskType::kOrientation, "", {2, 1, 0}, 0}};
  std::vector<TaskSpec> single_tasks = {{"com", TaskType::kCom, "", {2}, 0},
                                        {"body", TaskType::kOrientation, "", {1, 0}, 0},
                                        {"swing", TaskType::kFramePosition, "rfoot", {0, 1, 2}, 0},
                                        {"posture", TaskType::kJointPosition, "", {0, 1, 2, 3, 4, 5}, 1}};
  wbosc::WboscOptions wopt;
  wopt.torque_limit = Eigen::VectorXd::Constant(6, 150.0);
  wbosc::WboscController dual(model, {{"lfoot"}, {"rfoot"}}, dual_tasks, wopt);
  wbosc::WboscController statics(model, {{"lfoot"}, {"rfoot"}}, dual_tasks, wopt);
  wbosc::WboscController single(model, {{"lfoot"}}, single_tasks, wopt);
  wbosc::WboscController qp(model, {{"lfoot"}, {"rfoot"}}, dual_tasks, wopt);
  wbosc::WboscOptions infeasible_opt = wopt;
  infeasible_opt.contact_qp.min_normal_force = 5000.0;  // above the robot's weight: always the fallback
  infeasible_opt.contact_qp.max_normal_force = 6000.0;
  wbosc::WboscController qp_fallback(model, {{"lfoot"}, {"rfoot"}}, dual_tasks, infeasible_opt);
  qp.internal_force_mode = wbosc::InternalForceMode::kQp;
  qp.internal_force_feedback = true;
  qp.internal_force_gain = 1.0;
  qp_fallback.internal_force_mode = wbosc::InternalForceMode::kQp;
  dual.internal_force_reference[0] = 50.0;
  dual.internal_force_feedback = true;
  dual.internal_force_gain = 2.0;
  statics.internal_force_mode = wbosc::InternalForceMode::kStatics;
  q.tail(6) << 0.02, -0.71, 1.73, -0.02, -0.71, 1.73;
  v.setZero();
  CHECK(model.update(q, v) == wbosc::Status::kOk);
  CHECK(dual.compute(model) == wbosc::Status::kOk);  // first ticks outside the counted scope
  CHECK(statics.compute(model) == wbosc::Status::kOk);
  CHECK(single.compute(model) == wbosc::Status::kOk);
  CHECK(qp.compute(model) == wbosc::Status::kOk);
  CHECK(qp_fallback.compute(model) == wbosc::Status::kOk);
  long tick_allocations = -1;
  long per_controller[5] = {0, 0, 0, 0, 0};
  int qp_optimal = 0, qp_fallbacks = 0;
  int ok_ticks = 0;
  {
    alloc_counter::Scope scope;
    for (int k = 0; k < 100; ++k) {
      q[7 + k % 6] += 0.001;
      v[k % model.nv()] = 0.05 * (k % 7);
      (void)model.update(q, v);
      dual.measured_joint_torque = dual.torque();
      single.task(2).desired_position[0] = 0.001 * k;
      single.task(2).feedforward_force[2] = -0.5 * k;  // transition force ramp
      long before = alloc_counter::count();
      ok_ticks += dual.compute(model) == wbosc::Status::kOk;
      per_controller[0] += alloc_counter::count() - before;
      before = alloc_counter::count();
      ok_ticks += statics.compute(model) == wbosc::Status::kOk;
      per_controller[1] += alloc_counter::count() - before;
      before = alloc_counter::count();
      ok_ticks += single.compute(model) == wbosc::Status::kOk;
      per_controller[2] += alloc_counter::count() - before;
      qp.measured_joint_torque = qp.torque();
      before = alloc_counter::count();
      ok_ticks += qp.compute(model) == wbosc::Status::kOk;
      per_controller[3] += alloc_counter::count() - before;
      qp_optimal += qp.contactForceQpStatus() == wbosc::ContactForceQp::Status::kOptimal;
      before = alloc_counter::count();
      ok_ticks += qp_fallback.compute(model) == wbosc::Status::kOk;
      per_controller[4] += alloc_counter::count() - before;
      qp_fallbacks += qp_fallback.internalForceFallback();
    }
    single.task(0).desired_position[0] = std::nan("");
    (void)single.compute(model);  // error path: safe command, no allocation
    tick_allocations = scope.allocations();
  }
  std::printf("allocations in 501 controller ticks: %ld (ok ticks %d; dual %ld, statics %ld, single %ld, qp %ld, qp fallback %ld;"
              " qp optimal %d, fallbacks %d)\n",
              tick_allocations, ok_ticks, per_controller[0], per_controller[1], per_controller[2], per_controller[3],
              per_controller[4], qp_optimal, qp_fallbacks);
  CHECK(ok_ticks == 500);
  CHECK(qp_optimal > 0);  // both branches of the QP mode ran in the counted scope
  CHECK(qp_fallbacks == 100);
  CHECK(tick_allocations == 0);
  CHECK(single.torque().allFinite());

  // ---- the QP controller: dual support with torque limits and a contact released by its force
  // bound, single support with the paper's task set, an infeasible problem (the equality-only
  // fallback), and the error path. With eiquadprog (the default solver) nothing allocates; ProxSuite
  // 0.8's dense update() allocates (its count is printed, not asserted: a property of ProxSuite,
  // and why eiquadprog is the shipped default, docs/benchmarks.md)
  {
    wbosc::QpControllerOptions qo;
    qo.torque_limit = Eigen::VectorXd::Constant(6, 150.0);
    std::vector<std::unique_ptr<wbosc::QpController>> qps;
    for (const char* solver : {"eiquadprog", "proxsuite"}) {
      qo.solver = solver;
      qps.push_back(std::make_unique<wbosc::QpController>(model, std::vector<wbosc::ContactSpec>{{"lfoot"}, {"rfoot"}},
                                                           dual_tasks, qo));
      qps.push_back(std::make_unique<wbosc::QpController>(model, std::vector<wbosc::ContactSpec>{{"lfoot"}}, single_tasks, qo));
    }
    wbosc::QpControllerOptions tight = qo;
    tight.solver = "eiquadprog";
    tight.torque_limit = Eigen::VectorXd::Constant(6, 0.5);  // with 5 kN under each foot: always the fallback
    tight.min_normal_force = 5000.0;
    tight.max_normal_force = 6000.0;
    auto infeasible = std::make_unique<wbosc::QpController>(model, std::vector<wbosc::ContactSpec>{{"lfoot"}, {"rfoot"}},
                                                             dual_tasks, tight);
    qps.push_back(std::move(infeasible));
    qps[0]->internal_force_feedback = true;
    qps[0]->internal_force_gain = 1.0;
    qps[2]->internal_force_mode = wbosc::InternalForceMode::kQp;
    for (auto& c : qps) CHECK(c->compute(model) == wbosc::Status::kOk);  // first ticks outside the counted scope
    int optimal = 0, fallbacks = 0, ok = 0;
    long qp_allocations = -1;
    long per_qp[5] = {0, 0, 0, 0, 0};
    {
      alloc_counter::Scope scope;
      for (int k = 0; k < 100; ++k) {
        q[7 + k % 6] += 0.0005;
        v[k % model.nv()] = 0.05 * (k % 7);
        (void)model.update(q, v);
        qps[0]->setNormalForceBound(1, 100.0 - k);  // the right foot released over the ticks
        qps[0]->measured_joint_torque = qps[0]->torque();
        for (std::size_t i = 0; i < qps.size(); ++i) {
          const long before = alloc_counter::count();
          ok += qps[i]->compute(model) == wbosc::Status::kOk;
          per_qp[i] += alloc_counter::count() - before;
          if (i + 1 < qps.size()) optimal += qps[i]->qpStatus() == wbosc::QpStatus::kOptimal;
        }
        fallbacks += qps.back()->fallback();
      }
      qps[1]->task(0).desired_position[0] = std::nan("");
      ok += qps[1]->compute(model) == wbosc::Status::kOk;  // error path: safe command, no allocation
      qp_allocations = scope.allocations();
    }
    std::printf("allocations in %d QP controller ticks: %ld (ok %d, optimal %d of %d, fallbacks %d)\n",
                100 * static_cast<int>(qps.size()) + 1, qp_allocations, ok, optimal, 100 * static_cast<int>(qps.size() - 1),
                fallbacks);
    std::printf("  per controller: eiquadprog dual %ld, single %ld; proxsuite dual %ld, single %ld; fallback %ld\n", per_qp[0],
                per_qp[1], per_qp[2], per_qp[3], per_qp[4]);
    CHECK(qp_allocations == per_qp[2] + per_qp[3]);  // only ProxSuite's
    CHECK(per_qp[0] == 0 && per_qp[1] == 0 && per_qp[4] == 0);
    CHECK(ok == 100 * static_cast<int>(qps.size()));
    CHECK(optimal == 100 * static_cast<int>(qps.size() - 1));
    CHECK(fallbacks == 100);
    CHECK(qps[1]->torque().allFinite());
    for (int j = 0; j < 6; ++j) CHECK(std::abs(qps.back()->torque()[j]) <= 0.5);
  }

  // ---- what the tick leaves out and computes on demand (A⁻¹, the full Ψ): allocation-free too,
  // and the same as the tick's own quantities
  {
    CHECK(model.update(q, v) == wbosc::Status::kOk);
    CHECK(dual.compute(model) == wbosc::Status::kOk);
    const wbosc::ContactSet& cs = dual.contacts();
    long allocations_on_demand = -1;
    double psi_actuated_error = 0.0, drift_error = 0.0;
    {
      alloc_counter::Scope scope;
      const Eigen::MatrixXd& Ainv = model.massMatrixInverse();
      const Eigen::MatrixXd& psi = cs.constrainedInverseInertia();
      psi_actuated_error = (psi.rightCols(6) - cs.constrainedInverseInertiaActuated()).cwiseAbs().maxCoeff();
      (void)Ainv;
      allocations_on_demand = scope.allocations();
    }
    // c = J̄s J̇s q̇ + Ψ (b + g), here from the full Ψ (outside the counted scope: it allocates)
    const Eigen::VectorXd drift = cs.supportJacobianBar() * cs.supportJdotQdot() + cs.constrainedInverseInertia() * cs.biasForces();
    drift_error = (drift - cs.driftAcceleration()).cwiseAbs().maxCoeff() / std::max(1.0, drift.cwiseAbs().maxCoeff());
    std::printf("on demand: %ld allocations; |Ψ Uᵀ − Ψ.rightCols| %.3g, drift %.3g\n", allocations_on_demand,
                psi_actuated_error, drift_error);
    CHECK(allocations_on_demand == 0);
    CHECK(psi_actuated_error < 1e-12);
    CHECK(drift_error < 1e-12);
  }

  // ---- the estimator (Appendix C): gyro samples, mocap frames (fit, outlier pass, quaternion by
  // certified power iteration, gyro replay) and the per-tick base state, at the loop's rates
  wbosc::StateEstimatorOptions eo;
  eo.led_pattern = {{0.07, 0.14, 0.38}, {-0.07, 0.14, 0.38}, {-0.07, -0.14, 0.38}, {0.07, -0.14, 0.38},
                    {0.07, 0.0, -0.02}, {-0.075, 0.0, 0.2}, {0.075, 0.0, 0.0}};
  eo.foot_frames = {model.trackedFrameIndex("lfoot"), model.trackedFrameIndex("rfoot")};
  wbosc::StateEstimator est(model, eo);
  wbosc::SensorReadings in;
  in.num_leds = 7;
  in.num_contacts = 2;
  in.contact = {true, true};
  in.joint_position = q.tail(6);
  in.joint_velocity = Eigen::VectorXd::Zero(6);
  const Eigen::Vector3d w(0.05, -0.1, 0.02);
  auto frame = [&](double stamp) {  // the LEDs of a torso rotating at w about the start pose
    const Eigen::Matrix3d R = Eigen::AngleAxisd(w.norm() * stamp, w.normalized()).toRotationMatrix();
    for (int i = 0; i < 7; ++i) {
      in.led[static_cast<std::size_t>(i)] = Eigen::Vector3d(0.0, 0.0, 0.9) + R * eo.led_pattern[static_cast<std::size_t>(i)];
      in.led_visible[static_cast<std::size_t>(i)] = i != 3;  // one occluded LED
    }
    in.led[0].x() += stamp > 0.5 ? 0.05 : 0.0;  // an outlier in later frames
    in.mocap_stamp = stamp;
  };
  double t = 0.0;
  int frames = 0;
  auto tick = [&]() {
    t += 1.0 / 1500.0;
    in.imu_stamp = t;
    in.gyro = w;
    in.mocap_fresh = static_cast<int>(t * 480.0) > frames;
    if (in.mocap_fresh) frame(static_cast<double>(++frames) / 480.0 - 0.005);
    est.update(t, in, model);
  };
  for (int k = 0; k < 300; ++k) tick();  // initialised outside the counted scope
  CHECK(est.initialized());
  long estimator_allocations = -1;
  {
    alloc_counter::Scope scope;
    for (int k = 0; k < 1500; ++k) tick();  // 1 s: 480 frames
    estimator_allocations = scope.allocations();
  }
  std::printf("allocations in 1500 estimator ticks (%d mocap frames in all): %ld\n", frames, estimator_allocations);
  CHECK(estimator_allocations == 0);
  CHECK(est.q().allFinite() && est.v().allFinite());

  // ---- the behaviours' fault checks (fault_monitor.hpp): every detection path and its
  // substitute readings (gyro spike and saturation, mocap outage, both stuck switches, a frozen
  // encoder, torque tracking) and the safe state's command, in the tick's rhythm
  wbosc::FaultMonitor monitor;
  wbosc::FaultMonitorOptions fo;
  fo.mocap_timeout = 0.3;
  monitor.configure(6, fo);
  wbosc::SensorReadings raw = in, clean;
  raw.motor_position = raw.joint_position;
  raw.motor_velocity = Eigen::VectorXd::Zero(6);
  raw.spring_torque = Eigen::VectorXd::Zero(6);
  wbosc::JointVector tau_cmd = Eigen::VectorXd::Zero(6);
  wbosc::RobotCommand safe_cmd;
  safe_cmd.torque = Eigen::VectorXd::Zero(6);
  std::array<bool, wbosc::kMaxContacts> expected{true, true, false, false};
  std::array<double, wbosc::kMaxContacts> clearance{0.0, 0.0, 0.0, 0.0};
  double tm = 0.0;
  auto monitor_tick = [&](int k) {
    tm += 1.0 / 1500.0;
    raw.joint_stamp = tm;
    raw.imu_stamp = tm;
    raw.gyro = w;
    if (k >= 100 && k < 110) raw.gyro.x() += 5.0;   // spike
    if (k >= 200 && k < 210) raw.gyro.y() = 40.0;   // saturation
    expected[1] = k < 300;                           // the right foot swings from tick 300
    clearance[1] = k < 300 ? 0.0 : 0.05;
    raw.contact[0] = k < 400;                        // left switch stuck open from 400 (stance foot)
    raw.contact[1] = true;                           // right switch stuck closed
    if (k < 500) raw.joint_position[2] = 1.7 + 0.001 * k;  // the left knee's encoder freezes at 500
    raw.motor_position[2] = 1.7 + 0.001 * k;
    tau_cmd[4] = k >= 600 ? 50.0 : 0.0;              // the right hip misses its command from 600
    monitor.check(tm, raw, expected, clearance, k < 700 ? tm - 0.006 : 700.0 / 1500.0 - 0.006, tau_cmd, true, clean);
    monitor.checkTilt(tm, Eigen::Matrix3d::Identity(), true);
    monitor.safeCommand(clean, 6, safe_cmd);
  };
  for (int k = 0; k < 10; ++k) monitor_tick(k);  // first ticks outside the counted scope
  long monitor_allocations = -1;
  {
    alloc_counter::Scope scope;
    for (int k = 10; k < 1500; ++k) monitor_tick(k);
    monitor_allocations = scope.allocations();
  }
  std::printf("allocations in 1490 fault-monitor ticks (%d fault events): %ld\n", monitor.log().size(), monitor_allocations);
  CHECK(monitor_allocations == 0);
  const unsigned flags = monitor.flags();
  for (int i = 0; i < monitor.log().size(); ++i) std::printf("  %s %d %.4f\n", wbosc::faultName(monitor.log()[i].fault), monitor.log()[i].index, monitor.log()[i].time);
  for (wbosc::Fault f : {wbosc::Fault::kContactStuckOpen, wbosc::Fault::kContactStuckClosed, wbosc::Fault::kEncoderFrozen,
                         wbosc::Fault::kTorqueTracking, wbosc::Fault::kSafeState})
    CHECK((flags >> static_cast<int>(f)) & 1u);
  bool spike = false, saturation = false, outage = false;
  for (int i = 0; i < monitor.log().size(); ++i) {
    spike |= monitor.log()[i].fault == wbosc::Fault::kGyroSpike;
    saturation |= monitor.log()[i].fault == wbosc::Fault::kGyroSaturation;
    outage |= monitor.log()[i].fault == wbosc::Fault::kMocapOutage;
  }
  CHECK(spike && saturation && outage && monitor.safe());
  CHECK(clean.joint_position.allFinite() && safe_cmd.torque.allFinite());

  // ---- the stepping behaviour's whole tick (fault checks, estimator, state machine, planner,
  // WBOSC) on a held robot's readings: dual support, lift-off, swing, planning, forced landing;
  // then a saturated gyro, rejected until the robot goes to the safe state
  wbosc::WalkingOptions wk;
  wk.urdf = std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf";
  wk.armature = Eigen::VectorXd::Constant(6, 0.1);
  wk.estimator.led_pattern = eo.led_pattern;
  // a perceived ground with a 7 cm step ahead: every tick queries it (heights, the CoM surface)
  wk.terrain.x0 = -1.0;
  wk.terrain.y0 = -0.5;
  wk.terrain.resolution = 0.02;
  wk.terrain.nx = 150;
  wk.terrain.ny = 50;
  wk.terrain.heights = Eigen::VectorXd::Zero(150 * 50);
  for (int iy = 0; iy < 50; ++iy)
    for (int ix = 0; ix < 150; ++ix)
      if (-1.0 + 0.02 * ix >= 0.1) wk.terrain.heights[iy * 150 + ix] = 0.07;
  wk.dual_gains = {Eigen::Vector4d(200, 200, 200, 200), Eigen::Vector4d::Zero(), Eigen::Vector4d(20, 20, 20, 20)};
  wk.single_gains = {Eigen::VectorXd::Constant(6, 200.0), Eigen::VectorXd::Zero(6), Eigen::VectorXd::Constant(6, 20.0)};
  wk.torque_limit_stance = Eigen::VectorXd::Constant(6, 150.0);
  wk.timing.release_time = 0.1;
  wk.replanning.replan_velocity_error = 1e-9; // re-plans in every landing check (a push)
  wk.planner.params.dual_time = 0.064;    // and the planner's double-support coast
  // the rules robots/hume.toml switches on, each evaluated on every step: the re-plan's and the
  // re-step's consistency checks, the re-step, the abort's pendulum comparison, the swing path's
  // clearance (landing and lifting), the step-down keep-out; every step is a "wide step"
  // (early_landing_travel 0): planned at lift-off, leading while it rises, landing as soon as planned
  wk.replanning.replan_consistency = 0.04;
  wk.foot_choice.restep_margin = 0.01;
  wk.foot_choice.restep_consistency = 0.04;
  wk.foot_choice.abort_margin = 0.01;
  wk.replanning.early_landing_travel = 0.0;
  wk.replanning.plan_at_liftoff = true;
  wk.swing.path_clearance = 0.02;
  wk.terrain_options.edge_keepout = 0.02;
  wk.terrain_options.drop_keepout = 0.04;
  // each built-in step strategy, with the same rules; the phase-space one also with each
  // internal-force method of the dual support, and with the QP controller in every phase
  // (contact switching by force bounds through the transitions)
  for (const auto& [strategy, method, controller] :
       {std::tuple{"phase_space", "reference", "wbosc"}, {"dcm", "reference", "wbosc"}, {"phase_space", "statics", "wbosc"},
        {"phase_space", "qp", "wbosc"}, {"phase_space", "reference", "qp"}, {"phase_space", "statics", "qp"}}) {
    wk.step_strategy = strategy;
    wk.internal_force_method = method;
    wk.controller = controller;
    wbosc::WalkingBehavior walker(wk);
    wbosc::RobotCommand walk_cmd;
    walk_cmd.torque = Eigen::VectorXd::Zero(6);
    in.motor_position = in.joint_position;
    in.motor_velocity = Eigen::VectorXd::Zero(6);
    in.spring_torque = Eigen::VectorXd::Zero(6);
    double tw = 0.0;
    int wframes = 0;
    auto walk_tick = [&](bool saturated) {
      tw += 1.0 / 1500.0;
      in.joint_stamp = tw;
      in.imu_stamp = tw;
      in.gyro = saturated ? Eigen::Vector3d(0.0, 40.0, 0.0) : Eigen::Vector3d::Zero();
      in.mocap_fresh = static_cast<int>(tw * 480.0) > wframes;
      if (in.mocap_fresh) {
        in.mocap_stamp = static_cast<double>(++wframes) / 480.0 - 0.005;
        for (int i = 0; i < 7; ++i) {
          in.led[static_cast<std::size_t>(i)] = Eigen::Vector3d(0.0, 0.0, 0.9) + eo.led_pattern[static_cast<std::size_t>(i)];
          in.led_visible[static_cast<std::size_t>(i)] = true;
        }
      }
      walker.tick(tw, in, walk_cmd);
    };
    for (int k = 0; k < 300; ++k) walk_tick(false);  // start-up and release outside the counted scope
    long walk_allocations = -1;
    {
      alloc_counter::Scope scope;
      for (int k = 0; k < 1500; ++k) walk_tick(false);  // 1 s: about three steps' phases
      for (int k = 0; k < 600; ++k) walk_tick(true);    // 0.4 s: rejected, then the safe state
      walk_allocations = scope.allocations();
    }
    std::printf("allocations in 2100 stepping ticks, %s, internal force %s, controller %s (%d steps, safe state %d): %ld\n",
                strategy, method, controller, walker.steps(), walker.safeState() ? 1 : 0, walk_allocations);
    CHECK(walk_allocations == 0);
    CHECK(walker.steps() >= 1 && walker.safeState() && walk_cmd.torque.allFinite());
  }

  // ---- a continuous joint ((cos, sin) in q): Hume with its left knee continuous. The model's
  // update, the joint angles both ways, a joint task on it and the estimator's writing of the
  // encoder angles into q allocate nothing either.
  {
    std::ifstream in_file(std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf");
    std::stringstream text;
    text << in_file.rdbuf();
    std::string urdf = text.str();
    const std::string from = "<joint name=\"l_knee\" type=\"revolute\">";
    CHECK(urdf.find(from) != std::string::npos);
    urdf.replace(urdf.find(from), from.size(), "<joint name=\"l_knee\" type=\"continuous\">");
    const std::string path = "hume_continuous_knee.urdf";  // in the test's working directory
    std::ofstream(path) << urdf;
    wbosc::RobotModel cm(path, opt);
    CHECK(cm.nq() == 14 && cm.nv() == 12 && cm.continuousJoints()[2]);
    Eigen::VectorXd cq = cm.neutralConfiguration(), cv = Eigen::VectorXd::Zero(cm.nv());
    Eigen::VectorXd angles(6), back(6);
    angles << 0.02, -0.71, 1.73, -0.02, -0.71, 1.73;
    cq[2] = 0.9;
    cm.setJointPositions(angles, cq);
    CHECK(cm.update(cq, cv) == wbosc::Status::kOk);
    wbosc::WboscController csingle(cm, {{"lfoot"}}, single_tasks, wopt);
    CHECK(csingle.compute(cm) == wbosc::Status::kOk);
    wbosc::StateEstimator cest(cm, eo);
    frame(0.9);  // one motion-capture frame initialises it
    in.mocap_fresh = true;
    in.imu_stamp = 0.9;
    in.gyro = w;
    in.joint_position = angles;
    cest.update(0.9, in, cm);
    CHECK(cest.initialized());
    in.mocap_fresh = false;
    Eigen::VectorXd cq_bad = cq;
    cq_bad[9] = cq_bad[10] = 0.0;  // the knee's (cos, sin) pair
    long c_allocations = -1;
    int c_ok = 0;
    {
      alloc_counter::Scope scope;
      for (int k = 0; k < 100; ++k) {
        angles[2] = 1.73 + 0.05 * k;  // the knee turns past π
        cm.setJointPositions(angles, cq);
        cv[k % cm.nv()] = 0.05 * (k % 7);
        c_ok += cm.update(cq, cv) == wbosc::Status::kOk;
        cm.jointPositions(cq, back);
        c_ok += std::abs(std::remainder(back[2] - angles[2], 2.0 * M_PI)) < 1e-12;
        csingle.task(3).desired_position[2] = -3.0;  // the shorter way is across ±π
        c_ok += csingle.compute(cm) == wbosc::Status::kOk;
        in.joint_position = angles;
        cest.update(1.0 + 0.001 * k, in, cm);  // writes the knee as (cos, sin) into its q
      }
      c_ok += cm.update(cq_bad, cv) == wbosc::Status::kBadJointAngle;  // the error path
      c_allocations = scope.allocations();
    }
    std::printf("allocations in 100 ticks with a continuous knee: %ld (ok %d of 301)\n", c_allocations, c_ok);
    CHECK(c_allocations == 0);
    CHECK(c_ok == 301);
    cm.jointPositions(cest.q(), back);
    CHECK(std::abs(std::remainder(back[2] - angles[2], 2.0 * M_PI)) < 1e-12 && std::abs(back[0] - angles[0]) < 1e-15);
    CHECK(std::abs(cest.q().segment<2>(9).norm() - 1.0) < 1e-12);
    CHECK(std::abs(std::remainder(csingle.task(3).error[2], 2.0 * M_PI) - csingle.task(3).error[2]) < 1e-12);
    CHECK(std::abs(csingle.task(3).error[2]) <= M_PI + 1e-12);
  }
  TEST_MAIN_END();
}
