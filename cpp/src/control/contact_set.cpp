#include "wbosc/control/contact_set.hpp"

#include <algorithm>
#include <stdexcept>

#include "small_product.hpp"

namespace wbosc {

ContactSet::ContactSet(const RobotModel& model, std::vector<ContactSpec> contacts) : specs_(std::move(contacts)) {
  nv_ = model.nv();
  na_ = model.numActuated();
  for (const auto& c : specs_) {
    if (!model.hasFrame(c.frame)) {
      std::string known;
      for (const auto& f : model.allFrameNames()) known += (known.empty() ? "" : ", ") + f;
      throw std::invalid_argument("contact frame '" + c.frame + "' is not a frame of model '" + model.name() +
                                  "' (frames: " + known + ")");
    }
    if (std::find(model.trackedFrames().begin(), model.trackedFrames().end(), c.frame) == model.trackedFrames().end()) {
      std::string known;
      for (const auto& f : model.trackedFrames()) known += (known.empty() ? "" : ", ") + f;
      throw std::invalid_argument("contact frame '" + c.frame + "' is a frame of model '" + model.name() +
                                  "' but not tracked (tracked: " + (known.empty() ? "none" : known) + ")");
    }
    frame_index_.push_back(model.trackedFrameIndex(c.frame));
    if (!(c.friction > 0.0) || !std::isfinite(c.friction))
      throw std::invalid_argument("contact '" + c.frame + "': friction coefficient must be positive");
    if (!(c.normal.norm() > 0.5) || !c.normal.allFinite())
      throw std::invalid_argument("contact '" + c.frame + "': normal must be a non-zero finite vector");
  }
  for (auto& c : specs_) c.normal.normalize();
  const int r = rows();
  Js_ = Eigen::MatrixXd::Zero(r, nv_);
  AinvJsT_ = Eigen::MatrixXd::Zero(nv_, r);
  solves_ = Eigen::MatrixXd::Zero(nv_, r + na_ + 1);
  JsAinvJsT_ = Eigen::MatrixXd::Zero(r, r);
  Jbar_ = Eigen::MatrixXd::Zero(nv_, r);
  psiUt_ = Eigen::MatrixXd::Zero(nv_, na_);
  psi_ = Eigen::MatrixXd::Zero(nv_, nv_);
  phi_ = Eigen::MatrixXd::Zero(na_, na_);
  Lstar_ = Eigen::MatrixXd::Zero(na_, na_);
  Jsdqd_ = Eigen::VectorXd::Zero(r);
  drift_ = Eigen::VectorXd::Zero(nv_);
  bg_ = Eigen::VectorXd::Zero(nv_);
  tmp_rows_ = Eigen::VectorXd::Zero(r);
  reaction_bias_ = Eigen::VectorXd::Zero(r);
  JbarAT_ = Eigen::MatrixXd::Zero(r, na_);
  tmp_nv_ = Eigen::VectorXd::Zero(nv_);
  lambda_s_.resize(r);
  phi_pinv_.resize(na_);
  const int n_int = numContacts() >= 2 ? numInternalForces(numContacts()) : 0;
  W_ = Eigen::MatrixXd::Zero(n_int, r);
  null_hint_ = Eigen::MatrixXd::Zero(na_, n_int);
  positions_.assign(specs_.size(), Eigen::Vector3d::Zero());
}

Status ContactSet::update(const RobotModel& model) noexcept {
  if (!model.updated()) return Status::kNotUpdated;
  const int k = numContacts();
  for (int i = 0; i < k; ++i) {
    const int f = frame_index_[static_cast<std::size_t>(i)];
    Js_.middleRows<3>(3 * i) = model.frameJacobian(f).topRows<3>();
    Jsdqd_.segment<3>(3 * i) = model.frameJdotQdot(f).head<3>();
    positions_[static_cast<std::size_t>(i)] = model.framePosition(f);
  }
  model_ = &model;
  psi_current_ = false;
  // (the small products below: coefficient-wise or blocked by their size, small_product.hpp)
  // one solve against the model's factor for every column needed: [A⁻¹Jsᵀ | A⁻¹Uᵀ | A⁻¹(b + g)]
  const int r = rows();
  bg_ = model.coriolis() + model.gravity();
  solves_.leftCols(r) = Js_.transpose();
  solves_.middleCols(r, na_).topRows(nv_ - na_).setZero();
  solves_.middleCols(r, na_).bottomRows(na_).setIdentity();
  solves_.col(r + na_) = bg_;
  model.solveMassMatrix(solves_);
  AinvJsT_ = solves_.leftCols(r);
  detail::setProduct(JsAinvJsT_, Js_, AinvJsT_);
  if (lambda_s_.compute(JsAinvJsT_, kSupportTolerance) < 0) return Status::kFactorizationFailed;
  detail::setProduct(Jbar_, AinvJsT_, lambda_s_.pinv());
  // Ψ Uᵀ = A⁻¹Uᵀ − J̄s (A⁻¹Jsᵀ)ᵀ Uᵀ: the actuated columns of A⁻¹ and the actuated rows of A⁻¹Jsᵀ
  psiUt_ = solves_.middleCols(r, na_);
  detail::subtractProduct(psiUt_, Jbar_, AinvJsT_.bottomRows(na_).transpose());
  phi_ = psiUt_.bottomRows(na_);
  // Φ's null space is known: torques Uᵀv = Jsᵀ f balanced by internal contact forces f = Wᵀ t
  // (Ψ Jsᵀ = 0), so v = (Js U)ᵀ Wᵀ t. The hinted pseudo-inverse checks and falls back itself.
  int rank;
  if (W_.rows() > 0) {
    internalForceMatrix(W_);
    null_hint_.noalias() = Js_.rightCols(na_).transpose() * W_.transpose();
    rank = phi_pinv_.compute(phi_, null_hint_, kActuatedTolerance);
  } else {
    rank = phi_pinv_.compute(phi_, kActuatedTolerance);
  }
  if (rank < 0) return Status::kFactorizationFailed;
  if (phi_pinv_.method() == SymmetricPseudoInverse::Method::kKnownNullSpace) {
    const auto Q = phi_pinv_.nullBasis();  // Φ Φ⁺ = I − Q Qᵀ
    Lstar_.noalias() = Q.lazyProduct(Q.transpose());
  } else {
    Lstar_.setIdentity();
    detail::subtractProduct(Lstar_, phi_, phi_pinv_.pinv());
  }
  // c = J̄s J̇s q̇ + Ψ (b + g) = A⁻¹(b + g) + J̄s (J̇s q̇ − Js A⁻¹(b + g))
  drift_ = solves_.col(r + na_);
  tmp_rows_ = Jsdqd_;
  detail::subtractProduct(tmp_rows_, Js_, drift_);
  detail::addProduct(drift_, Jbar_, tmp_rows_);
  // F_r(τ) = (U J̄s)ᵀ τ + e, e = Λs J̇s q̇ − J̄sᵀ (b + g): the τ-independent part once per update
  JbarAT_ = Jbar_.bottomRows(na_).transpose();
  detail::setProduct(reaction_bias_, lambda_s_.pinv(), Jsdqd_);
  reaction_bias_.noalias() -= Jbar_.transpose() * bg_;
  return Status::kOk;
}

const Eigen::MatrixXd& ContactSet::constrainedInverseInertia() const {
  if (!psi_current_ && model_) {
    psi_ = model_->massMatrixInverse();
    psi_.noalias() -= Jbar_ * AinvJsT_.transpose();
    psi_current_ = true;
  }
  return psi_;
}

void ContactSet::reactionForces(const RobotModel& model, const Eigen::Ref<const Eigen::VectorXd>& tau,
                                Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  // F_r = J̄sᵀ (Uᵀτ − b − g) + Λs J̇s q̇ = (U J̄s)ᵀ τ + e
  out = reaction_bias_;
  detail::addProduct(out, JbarAT_, tau);
  (void)model;
}

Eigen::MatrixXd ContactSet::nullSpaceProjector() const {
  return Eigen::MatrixXd::Identity(nv_, nv_) - Jbar_ * Js_;
}

Eigen::MatrixXd ContactSet::dynamicallyConsistentInverseUNs() const {
  return psiUt_ * phi_pinv_.pinv();
}

void ContactSet::internalForceMatrix(Eigen::Ref<Eigen::MatrixXd> w) const noexcept {
  w.setZero();
  const int k = numContacts();
  int row = 0;
  for (int i = 0; i < k; ++i) {
    for (int j = i + 1; j < k; ++j, ++row) {
      Eigen::Vector3d x = contactPosition(i) - contactPosition(j);
      const double n = x.norm();
      if (n > 1e-9) x /= n; else x.setZero();  // coincident contacts: no measurable tension
      w.block<1, 3>(row, 3 * i) = x.transpose();
      w.block<1, 3>(row, 3 * j) = -x.transpose();
    }
  }
}

}  // namespace wbosc
