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
  // solves against the factor: the same as A⁻¹ (computed on demand) times the right-hand side
  {
    const Eigen::MatrixXd Ainv = model.massMatrixInverse();
    CHECK((Ainv - Ainv.transpose()).norm() < 1e-12 * Ainv.norm());
    Eigen::MatrixXd X = Eigen::MatrixXd::Random(12, 9);
    Eigen::MatrixXd Y = X;
    model.solveMassMatrix(Y);
    CHECK((Y - Ainv * X).norm() < 1e-12 * (Ainv * X).norm());
    CHECK((A * Y - X).norm() < 1e-9 * X.norm());
    Eigen::VectorXd y = X.col(0);
    model.solveMassMatrix(y);
    CHECK((y - Y.col(0)).norm() < 1e-14 * Y.col(0).norm());
    Eigen::MatrixXd wide = Eigen::MatrixXd::Random(12, 60);  // beyond the workspace: Pinocchio's solve
    Eigen::MatrixXd wide_solved = wide;
    model.solveMassMatrix(wide_solved);
    CHECK((wide_solved - Ainv * wide).norm() < 1e-12 * (Ainv * wide).norm());
    Eigen::MatrixXd cols(12, 6);
    model.massMatrixInverseActuatedColumns(cols);
    CHECK((cols - Ainv.rightCols(6)).norm() < 1e-12 * Ainv.norm());
    Eigen::MatrixXd wrong_rows = Eigen::MatrixXd::Ones(11, 2);
    model.solveMassMatrix(wrong_rows);  // left unchanged
    CHECK((wrong_rows - Eigen::MatrixXd::Ones(11, 2)).norm() == 0.0);
    // a new update gives a new A⁻¹ (not the cached one of the previous state)
    Eigen::VectorXd q2 = q;
    q2[8] += 0.3;
    CHECK(model.update(q2, v) == wbosc::Status::kOk);
    CHECK((model.massMatrix() * model.massMatrixInverse() - Eigen::MatrixXd::Identity(12, 12)).norm() < 1e-9);
    CHECK((model.massMatrixInverse() - Ainv).norm() > 1e-6);
    CHECK(model.update(q, v) == wbosc::Status::kOk);
  }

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
