// RobotModel::update allocates nothing after construction (real-time contract).
#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "check.hpp"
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
  TEST_MAIN_END();
}
