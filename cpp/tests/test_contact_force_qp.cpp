// Method 2 of Sec. III (eq. 11/41): the contact-force QP (ContactForceQp) and WboscController's
// kQp internal-force mode, against method 1 (staticsInternalForces, the search the controller's
// statics mode runs).
//   (a) where no cone constraint is active and the statics problem has the same solution, the
//       QP's internal-force reference equals method 1's;
//   (b) over random contact problems and random robot states and commands, the QP's forces lie
//       inside the friction pyramids and the normal-force bounds (to solver tolerance);
//   (c) infeasible input gives the fallback (method 1's reference) and its status, never NaN.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "check.hpp"
#include "wbosc/control/contact_force_qp.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/model/robot_model.hpp"

namespace {

// W (1 x 6) and W⁺ = Wᵀ (W Wᵀ)⁻¹ for two contacts at p1, p2 (ContactSet::internalForceMatrix).
void lineForces(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, Eigen::MatrixXd& W, Eigen::MatrixXd& Wp) {
  const Eigen::Vector3d e = (p1 - p2).normalized();
  W = Eigen::MatrixXd::Zero(1, 6);
  W.block<1, 3>(0, 0) = e.transpose();
  W.block<1, 3>(0, 3) = -e.transpose();
  Wp = W.transpose() / (W * W.transpose())(0, 0);
}

// Largest violation of the pyramid and bound constraints by F_r (robot on environment), in N.
double worstViolation(const std::vector<wbosc::ContactSpec>& specs, const Eigen::VectorXd& fr,
                      const wbosc::ContactForceQpOptions& o) {
  double worst = 0.0;
  const int m = o.friction_facets;
  for (std::size_t c = 0; c < specs.size(); ++c) {
    const Eigen::Vector3d n = specs[c].normal.normalized();
    const Eigen::Vector3d f = -fr.segment<3>(3 * static_cast<int>(c));
    const double fn = n.dot(f);
    const Eigen::Vector3d ft = f - fn * n;
    // inscribed pyramid: the tangential force's support in every facet direction ≤ μ cos(π/m) f_n;
    // check it through the independent test |f_t| cos(angle to nearest facet normal) ≤ ...
    Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
    if (std::abs(n.x()) > std::abs(n.y())) axis = Eigen::Vector3d::UnitY();
    if (std::abs(n.dot(axis)) > std::abs(n.z())) axis = Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d t1 = (axis - n.dot(axis) * n).normalized(), t2 = n.cross(t1);
    for (int j = 0; j < m; ++j) {
      const double phi = 2.0 * M_PI * j / m;
      worst = std::max(worst, (std::cos(phi) * t1 + std::sin(phi) * t2).dot(ft) - specs[c].friction * std::cos(M_PI / m) * fn);
    }
    // and, implied by the pyramid being inscribed: inside the true cone
    worst = std::max(worst, ft.norm() - specs[c].friction * fn);
    worst = std::max(worst, o.min_normal_force - fn);
    worst = std::max(worst, fn - o.max_normal_force);
  }
  return worst;
}

}  // namespace

int main() {
  using wbosc::ContactForceQp;
  using wbosc::ContactSpec;

  // ---- (a) the same problem for both methods. Two contacts on level ground (normals z), equal μ,
  // the line between them horizontal: the internal force x moves only the along-line tangential
  // components, t_1 = d + x/2, t_2 = d − x/2 (W⁺ = Wᵀ/2), never the normal loads. With equal normal
  // loads n and equal across-line components c at both feet, method 1's max-min margin
  // μ n − sqrt(t_c² + c²) and the QP's Σ (t_c² + c²)/μ² are both optimal where t_1 = t_2: the same
  // x. Forces of the task torques carrying an internal component x0 make that optimum x = −x0 ≠ 0.
  {
    const std::vector<ContactSpec> specs = {{"l", Eigen::Vector3d::UnitZ(), 0.7}, {"r", Eigen::Vector3d::UnitZ(), 0.7}};
    Eigen::MatrixXd W, Wp;
    const Eigen::Vector3d p1(0.03, 0.14, 0.0), p2(-0.05, -0.14, 0.0);
    lineForces(p1, p2, W, Wp);
    const Eigen::Vector3d e = (p1 - p2).normalized(), across = Eigen::Vector3d::UnitZ().cross(e);
    for (double x0 : {0.0, 30.0, -12.5}) {
      Eigen::VectorXd f(6);  // robot on environment: −(ground forces)
      f.segment<3>(0) = -(95.0 * Eigen::Vector3d::UnitZ() + 4.0 * e + 6.0 * across);
      f.segment<3>(3) = -(95.0 * Eigen::Vector3d::UnitZ() + 4.0 * e + 6.0 * across);
      f += Wp * Eigen::VectorXd::Constant(1, x0);
      ContactForceQp qp(2);
      CHECK(qp.solve(specs, f, Wp) == ContactForceQp::Status::kOptimal);
      Eigen::VectorXd statics = Eigen::VectorXd::Zero(1);
      wbosc::staticsInternalForces(specs, f, Wp, statics);
      const double qp_x = qp.internalForces()[0];
      std::printf("(a) x0 = %6.2f: method 1 %.9f, method 2 %.9f, %d iterations\n", x0, statics[0], qp_x, qp.iterations());
      CHECK_NEAR(statics[0], -x0, 1e-6);  // the search finds the analytic optimum
      // ε ‖x‖² biases the QP toward 0 by ε/(ε + 2·¼/μ²) ≈ 1e-6 relative
      CHECK_NEAR(qp_x, statics[0], 1e-5 * std::abs(x0) + 1e-6);
      // eq. 11 on F_r,ref = f + W⁺x: W F_r,ref = x0 + x, the internal force of the result (≈ 0 here)
      CHECK_NEAR((W * qp.reactionForces())[0], x0 + qp_x, 1e-9 * (1.0 + std::abs(x0)));
      CHECK(worstViolation(specs, qp.reactionForces(), qp.options()) <= 1e-9);  // no constraint active or violated
    }
    // unequal normal loads: the problems differ (method 1 balances margins, the QP friction use),
    // so the two answers must differ: the test above is not passing by coincidence
    Eigen::VectorXd f(6);
    f.segment<3>(0) = -(140.0 * Eigen::Vector3d::UnitZ() + 4.0 * e + 6.0 * across);
    f.segment<3>(3) = -(50.0 * Eigen::Vector3d::UnitZ() + 4.0 * e + 6.0 * across);
    f += Wp * Eigen::VectorXd::Constant(1, 20.0);
    ContactForceQp qp(2);
    CHECK(qp.solve(specs, f, Wp) == ContactForceQp::Status::kOptimal);
    Eigen::VectorXd statics = Eigen::VectorXd::Zero(1);
    wbosc::staticsInternalForces(specs, f, Wp, statics);
    std::printf("(a) unequal loads: method 1 %.6f, method 2 %.6f\n", statics[0], qp.internalForces()[0]);
    CHECK(std::abs(statics[0] - qp.internalForces()[0]) > 1.0);
  }

  // ---- (b) random two- and three-contact problems: optimal solves satisfy every constraint
  {
    std::mt19937 rng(29);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int optimal = 0, infeasible = 0, total = 0;
    double worst = 0.0;
    for (int trial = 0; trial < 2000; ++trial) {
      const int k = trial % 3 == 0 ? 3 : 2;
      std::vector<ContactSpec> specs;
      std::vector<Eigen::Vector3d> p;
      for (int c = 0; c < k; ++c) {
        const Eigen::Vector3d n = (Eigen::Vector3d::UnitZ() + 0.5 * Eigen::Vector3d(u(rng), u(rng), 0.0)).normalized();
        specs.push_back({"c" + std::to_string(c), n, 0.6 + 0.3 * u(rng)});
        p.emplace_back(0.3 * u(rng), 0.3 * u(rng), 0.1 * u(rng));
      }
      // W for k contacts (one row per pair i < j), W⁺ = Wᵀ (W Wᵀ)⁻¹
      const int n_int = k * (k - 1) / 2;
      Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n_int, 3 * k);
      int r = 0;
      for (int i = 0; i < k; ++i)
        for (int j = i + 1; j < k; ++j, ++r) {
          const Eigen::Vector3d e = (p[static_cast<std::size_t>(i)] - p[static_cast<std::size_t>(j)]).normalized();
          W.block<1, 3>(r, 3 * i) = e.transpose();
          W.block<1, 3>(r, 3 * j) = -e.transpose();
        }
      const Eigen::MatrixXd Wp = W.transpose() * (W * W.transpose()).inverse();
      Eigen::VectorXd f(3 * k);
      for (int c = 0; c < k; ++c) f.segment<3>(3 * c) = -Eigen::Vector3d(30.0 * u(rng), 30.0 * u(rng), 150.0 + 120.0 * u(rng));
      wbosc::ContactForceQpOptions o;
      o.friction_facets = 4 + trial % 5;
      ContactForceQp qp(k, o);
      const ContactForceQp::Status s = qp.solve(specs, f, Wp);
      ++total;
      if (s == ContactForceQp::Status::kOptimal) {
        ++optimal;
        worst = std::max(worst, worstViolation(specs, qp.reactionForces(), o));
        CHECK(((W * qp.reactionForces()) - W * f - qp.internalForces()).norm() <= 1e-9 * (1.0 + f.norm()));
        // the net force and moment of F_r,ref are the task torques' (only internal forces change)
        CHECK(((qp.reactionForces() - f) - Wp * qp.internalForces()).norm() <= 1e-9 * (1.0 + qp.internalForces().norm()));
      } else {
        CHECK(s == ContactForceQp::Status::kInfeasible);
        ++infeasible;
      }
    }
    std::printf("(b) %d random problems: %d optimal, %d infeasible; worst constraint violation %.3g N\n", total, optimal,
                infeasible, worst);
    CHECK(worst <= 1e-8);
    CHECK(optimal > total / 2);  // the draws are mostly feasible: the check above saw real solutions
    CHECK(infeasible > 0);       // and some are not: the infeasible branch ran
  }

  // ---- the controller: Hume in dual support, random states and CoM/body commands
  wbosc::RobotModelOptions mo;
  mo.tracked_frames = {"lfoot", "rfoot"};
  mo.armature = Eigen::VectorXd::Constant(6, 0.1);
  wbosc::RobotModel model(std::string(WBOSC_MODELS_DIR) + "/hume/hume.urdf", mo);
  std::vector<wbosc::TaskSpec> tasks = {{"com", wbosc::TaskType::kCom, "", {0, 1, 2}, 0},
                                        {"body", wbosc::TaskType::kOrientation, "", {2, 1, 0}, 0}};
  const std::vector<ContactSpec> feet = {{"lfoot", Eigen::Vector3d::UnitZ(), 0.6}, {"rfoot", Eigen::Vector3d::UnitZ(), 0.6}};
  wbosc::WboscController qpc(model, feet, tasks);
  qpc.internal_force_mode = wbosc::InternalForceMode::kQp;
  for (int i = 0; i < 2; ++i) {
    qpc.task(i).kp.setConstant(100.0);
    qpc.task(i).kd.setConstant(20.0);
  }
  Eigen::VectorXd q = model.neutralConfiguration(), v = Eigen::VectorXd::Zero(model.nv());
  q[2] = 0.9;
  {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int qp_optimal = 0, fallbacks = 0;
    double worst = 0.0;
    for (int trial = 0; trial < 200; ++trial) {
      q.tail(6) << 0.05 * u(rng), -0.7 + 0.15 * u(rng), 1.7 + 0.2 * u(rng), 0.05 * u(rng), -0.7 + 0.15 * u(rng),
          1.7 + 0.2 * u(rng);
      q.segment<4>(3) = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()))
                            .coeffs();
      for (int i = 0; i < model.nv(); ++i) v[i] = 0.3 * u(rng);
      CHECK(model.update(q, v) == wbosc::Status::kOk);
      qpc.task(0).desired_position = model.comPosition() + 0.02 * Eigen::Vector3d(u(rng), u(rng), u(rng));
      qpc.task(0).desired_acceleration = Eigen::Vector3d(2.0 * u(rng), 2.0 * u(rng), 2.0 * u(rng));
      CHECK(qpc.compute(model) == wbosc::Status::kOk);
      CHECK(qpc.torque().allFinite());
      CHECK(qpc.internal_force_reference.allFinite());
      if (qpc.contactForceQpStatus() == ContactForceQp::Status::kOptimal) {
        ++qp_optimal;
        CHECK(!qpc.internalForceFallback());
        worst = std::max(worst, worstViolation(feet, qpc.contactForceQp().reactionForces(), qpc.contactForceQp().options()));
        // eq. 11: the reference fed to WBOSC is W_int F_r,ref
        CHECK_NEAR(qpc.internal_force_reference[0], (qpc.internalForceMatrix() * qpc.contactForceQp().reactionForces())[0],
                   1e-9 * (1.0 + std::abs(qpc.internal_force_reference[0])));
      } else {
        ++fallbacks;
        CHECK(qpc.internalForceFallback());
        CHECK(qpc.contactForceQpStatus() == ContactForceQp::Status::kInfeasible);
      }
    }
    std::printf("(b) controller, 200 random states: %d QP optimal, %d fallbacks; worst violation %.3g N\n", qp_optimal,
                fallbacks, worst);
    CHECK(qp_optimal >= 50);
    CHECK(worst <= 1e-8);
  }

  // ---- (c) infeasible: a minimum normal force above the robot's weight. The fallback is method 1
  // at the same state: the same reference and torque as a statics-mode controller, status kOk,
  // the QP's status reported.
  {
    wbosc::WboscOptions wo;
    wo.contact_qp.min_normal_force = 2000.0;
    wo.contact_qp.max_normal_force = 3000.0;
    wbosc::WboscController bad(model, feet, tasks, wo);
    bad.internal_force_mode = wbosc::InternalForceMode::kQp;
    wbosc::WboscController ref(model, feet, tasks);
    ref.internal_force_mode = wbosc::InternalForceMode::kStatics;
    q.tail(6) << 0.02, -0.71, 1.73, -0.02, -0.71, 1.73;
    q.segment<4>(3) << 0, 0, 0, 1;
    v.setZero();
    CHECK(model.update(q, v) == wbosc::Status::kOk);
    for (auto* c : {&bad, &ref}) c->task(0).desired_position = model.comPosition();
    CHECK(bad.compute(model) == wbosc::Status::kOk);
    CHECK(ref.compute(model) == wbosc::Status::kOk);
    std::printf("(c) infeasible: QP status %s, fallback %d, reference %.6f (statics %.6f)\n",
                wbosc::toString(bad.contactForceQpStatus()), bad.internalForceFallback(), bad.internal_force_reference[0],
                ref.internal_force_reference[0]);
    CHECK(bad.contactForceQpStatus() == ContactForceQp::Status::kInfeasible);
    CHECK(bad.internalForceFallback());
    CHECK(bad.internal_force_reference[0] == ref.internal_force_reference[0]);
    CHECK((bad.torque() - ref.torque()).norm() == 0.0);
    CHECK(bad.torque().allFinite());
    // non-finite solver input: reported as such, never a NaN reference
    ContactForceQp qp(2);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(6);
    f[2] = std::nan("");
    CHECK(qp.solve(feet, f, Eigen::MatrixXd::Zero(6, 1)) == ContactForceQp::Status::kNonFinite);
    CHECK(qp.solve(feet, Eigen::VectorXd::Zero(5), Eigen::MatrixXd::Zero(6, 1)) == ContactForceQp::Status::kFailed);
  }
  // bad options throw at construction (never in the tick)
  int threw = 0;
  for (int bad = 0; bad < 4; ++bad) {
    wbosc::ContactForceQpOptions o;
    if (bad == 0) o.friction_facets = 2;
    if (bad == 1) o.min_normal_force = -1.0;
    if (bad == 2) o.max_normal_force = 0.5;
    if (bad == 3) o.regularization = std::nan("");
    try {
      ContactForceQp qp(2, o);
    } catch (const std::invalid_argument&) {
      ++threw;
    }
  }
  CHECK(threw == 4);
  TEST_MAIN_END();
}
