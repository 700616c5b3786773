// RobotModel through the installed C++ package: shapes, identities, errors as values.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <stdexcept>
#include <string>

#include "check.hpp"
#include "wbosc/model/robot_model.hpp"

int main() {
  const std::string urdf = std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf";
  wbosc::RobotModelOptions opt;
  opt.tracked_frames = {"lfoot", "rfoot"};
  wbosc::RobotModel model(urdf, opt);
  CHECK(model.nq() == 13);
  CHECK(model.nv() == 12);
  CHECK(model.numActuated() == 6);
  CHECK_NEAR(model.totalMass(), 23.3522, 1e-9);

  Eigen::VectorXd q = model.neutralConfiguration();
  Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(model.nv(), -1.0, 1.0);
  q.tail(6) << 0.02, -0.71, 1.73, -0.02, -0.71, 1.73;
  CHECK(model.update(q, v) == wbosc::Status::kOk);
  const Eigen::MatrixXd& A = model.massMatrix();
  CHECK((A - A.transpose()).norm() < 1e-12);
  CHECK((A * model.massMatrixInverse() - Eigen::MatrixXd::Identity(12, 12)).norm() < 1e-9);
  CHECK(Eigen::LLT<Eigen::MatrixXd>(A).info() == Eigen::Success);
  // gravity on the base equals the total weight along world z (base orientation is identity)
  CHECK_NEAR(model.gravity()[2], model.totalMass() * 9.81, 1e-9);
  // the CoM velocity is the CoM Jacobian times v
  CHECK((model.comVelocity() - model.comJacobian() * v).norm() < 1e-12);

  // errors as values, previous results kept
  const Eigen::MatrixXd A_before = A;
  Eigen::VectorXd q_bad = q;
  q_bad[9] = INFINITY;
  CHECK(model.update(q_bad, v) == wbosc::Status::kNonFiniteInput);
  CHECK(model.lastErrorIndex() == 9);
  CHECK(model.update(q.head(7), v) == wbosc::Status::kWrongSize);
  Eigen::VectorXd q_zero_quat = q;
  q_zero_quat.segment<4>(3).setZero();
  CHECK(model.update(q_zero_quat, v) == wbosc::Status::kBadQuaternion);
  CHECK((model.massMatrix() - A_before).norm() == 0.0);

  // construction errors name the problem
  bool threw = false;
  try {
    wbosc::RobotModelOptions bad;
    bad.tracked_frames = {"no_such_frame"};
    wbosc::RobotModel m2(urdf, bad);
  } catch (const std::invalid_argument& e) {
    threw = std::string(e.what()).find("no_such_frame") != std::string::npos;
  }
  CHECK(threw);
  TEST_MAIN_END();
}
