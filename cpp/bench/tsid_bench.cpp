// TSID on the same model, state and task sets as `wbosc bench` (paper Sec. VI-A):
//   dual support:   point contacts on both feet; CoM z, torso yaw/pitch/roll
//   single support: point contact on the left foot; CoM z, torso pitch/roll, right foot x/y/z
// one tick = computeProblemData (TSID's model update: Pinocchio computeAllTerms, task and contact
// terms) + the HQP solve with TSID's fastest bundled solver (eiquadprog-fast).
//
// usage: tsid_bench URDF SAMPLES q0 ... q_{nq-1} v0 ... v_{nv-1}
// prints one JSON object: {"dual": [us, ...], "single": [...], "dual_solved": bool, ...}
#include <tsid/contacts/contact-point.hpp>
#include <tsid/formulations/inverse-dynamics-formulation-acc-force.hpp>
#include <tsid/robots/robot-wrapper.hpp>
#include <tsid/solvers/solver-HQP-factory.hxx>
#include <tsid/solvers/utils.hpp>
#include <tsid/tasks/task-com-equality.hpp>
#include <tsid/tasks/task-se3-equality.hpp>
#include <tsid/trajectories/trajectory-base.hpp>

#include <pinocchio/multibody/joint/joint-free-flyer.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

using namespace tsid;

namespace {

struct Result {
  std::vector<double> us;
  bool solved = true;
};

Result timeProblem(const std::string& urdf, const Eigen::VectorXd& q, const Eigen::VectorXd& v, bool dual, int n) {
  robots::RobotWrapper robot(urdf, std::vector<std::string>{}, pinocchio::JointModelFreeFlyer(), false);
  InverseDynamicsFormulationAccForce formulation("tsid", robot, false);
  formulation.computeProblemData(0.0, q, v);  // kinematics for the references below
  const pinocchio::Data& data = formulation.data();
  const Eigen::Vector3d up(0.0, 0.0, 1.0);
  std::vector<std::shared_ptr<contacts::ContactPoint>> contacts;
  for (const char* foot : dual ? std::vector<const char*>{"lfoot", "rfoot"} : std::vector<const char*>{"lfoot"}) {
    auto c = std::make_shared<contacts::ContactPoint>(std::string("contact_") + foot, robot, foot, up, 0.8, 0.0, 1000.0);
    c->Kp(10.0 * Eigen::VectorXd::Ones(3));
    c->Kd(2.0 * std::sqrt(10.0) * Eigen::VectorXd::Ones(3));
    c->useLocalFrame(false);
    pinocchio::SE3 ref = robot.framePosition(data, robot.model().getFrameId(foot));
    c->setReference(ref);
    formulation.addRigidContact(*c, 1e-5);
    contacts.push_back(c);
  }
  tasks::TaskComEquality com("com", robot);
  Eigen::VectorXd com_mask = Eigen::Vector3d(0, 0, 1);
  com.setMask(com_mask);
  com.Kp(270.0 * Eigen::VectorXd::Ones(3));
  com.Kd(10.0 * Eigen::VectorXd::Ones(3));
  trajectories::TrajectorySample com_ref(3);
  com_ref.setValue(robot.com(data) + Eigen::Vector3d(0, 0, 0.01));
  com.setReference(com_ref);
  formulation.addMotionTask(com, 1.0, 1);

  tasks::TaskSE3Equality body("body", robot, "torso");
  Eigen::VectorXd body_mask(6);
  // angular rows are roll, pitch, yaw: all three in dual support, yaw free in single support
  if (dual) body_mask << 0, 0, 0, 1, 1, 1;
  else body_mask << 0, 0, 0, 1, 1, 0;
  body.setMask(body_mask);
  body.Kp(200.0 * Eigen::VectorXd::Ones(6));
  body.Kd(15.0 * Eigen::VectorXd::Ones(6));
  trajectories::TrajectorySample body_ref(12, 6);
  Eigen::VectorXd body_vec(12);
  math::SE3ToVector(pinocchio::SE3::Identity(), body_vec);
  body_ref.setValue(body_vec);
  body.setReference(body_ref);
  formulation.addMotionTask(body, 1.0, 1);

  std::unique_ptr<tasks::TaskSE3Equality> swing;
  trajectories::TrajectorySample swing_ref(12, 6);
  if (!dual) {
    swing = std::make_unique<tasks::TaskSE3Equality>("swing", robot, "rfoot");
    Eigen::VectorXd swing_mask(6);
    swing_mask << 1, 1, 1, 0, 0, 0;
    swing->setMask(swing_mask);
    swing->Kp(300.0 * Eigen::VectorXd::Ones(6));
    swing->Kd(40.0 * Eigen::VectorXd::Ones(6));
    pinocchio::SE3 ref = robot.framePosition(data, robot.model().getFrameId("rfoot"));
    ref.translation() += Eigen::Vector3d(0.02, 0.0, 0.03);
    Eigen::VectorXd vec(12);
    math::SE3ToVector(ref, vec);
    swing_ref.setValue(vec);
    swing->setReference(swing_ref);
    formulation.addMotionTask(*swing, 1.0, 1);
  }

  auto* solver = solvers::SolverHQPFactory::createNewSolver(solvers::SOLVER_HQP_EIQUADPROG_FAST, "qp");
  solver->resize(formulation.nVar(), formulation.nEq(), formulation.nIn());
  Result r;
  auto tick = [&] {
    const solvers::HQPData& hqp = formulation.computeProblemData(0.0, q, v);
    const solvers::HQPOutput& out = solver->solve(hqp);
    if (out.status != solvers::HQP_STATUS_OPTIMAL) r.solved = false;
    return formulation.getActuatorForces(out);
  };
  for (int i = 0; i < n / 10 + 10; ++i) tick();
  r.us.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const Eigen::VectorXd tau = tick();
    const auto t1 = std::chrono::steady_clock::now();
    if (!tau.allFinite()) r.solved = false;
    r.us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  delete solver;
  return r;
}

void printArray(const char* name, const Result& r, bool last) {
  std::printf("\"%s\": [", name);
  for (std::size_t i = 0; i < r.us.size(); ++i) std::printf(i ? ",%.4f" : "%.4f", r.us[i]);
  std::printf("], \"%s_solved\": %s%s", name, r.solved ? "true" : "false", last ? "" : ", ");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: tsid_bench URDF SAMPLES q... v...\n");
    return 2;
  }
  const std::string urdf = argv[1];
  const int n = std::atoi(argv[2]);
  std::vector<double> x;
  for (int i = 3; i < argc; ++i) x.push_back(std::atof(argv[i]));
  try {
    robots::RobotWrapper probe(urdf, std::vector<std::string>{}, pinocchio::JointModelFreeFlyer(), false);
    const int nq = probe.nq(), nv = probe.nv();
    if (static_cast<int>(x.size()) != nq + nv || n <= 0) {
      std::fprintf(stderr, "tsid_bench: expected %d + %d state values and a positive sample count\n", nq, nv);
      return 2;
    }
    const Eigen::VectorXd q = Eigen::Map<Eigen::VectorXd>(x.data(), nq);
    const Eigen::VectorXd v = Eigen::Map<Eigen::VectorXd>(x.data() + nq, nv);
    const Result dual = timeProblem(urdf, q, v, true, n);
    const Result single = timeProblem(urdf, q, v, false, n);
    std::printf("{");
    printArray("dual", dual, false);
    printArray("single", single, true);
    std::printf("}\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsid_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
