// Kernel sandwich covariance with a data-chosen bandwidth and a model-based floor.
// docs/math.md Eqs. (26)-(26c).
#include "covariance.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace imualign {

void ScoreSeries::add(const Vector3d& psi_k, const Matrix314d& j, bool keep_jacobian) {
  add(psi_k, j.transpose() * psi_k, j, keep_jacobian);
}

void ScoreSeries::add(const Vector3d& psi_k, const Vector14d& score_k, const Matrix314d& j, bool keep_jacobian) {
  score.push_back(score_k.cast<float>());
  psi.push_back(psi_k.cast<float>());
  if (keep_jacobian) jacobian.push_back(j);
}

namespace {

using Index = std::vector<int>;

// Politis (2003): the smallest lag m after which K consecutive autocorrelations of the influence
// are all within c sqrt(log10 n / n) of zero (c = 2), searched up to max_lag (Eq. 26b). Each
// autocorrelation is a sum over every window: one over a subsample of N products scatters by
// about 1/sqrt(N), which on long recordings exceeds the threshold, so that no lag would ever look
// quiet. The lags are taken in order and the search stops at the first quiet stretch, or when
// it would pass max_products products (then: not found).
std::optional<std::size_t> politis_lag(const std::vector<Eigen::Vector3f>& psi, std::size_t max_lag,
                                       double max_products) {
  const std::size_t n = psi.size();
  auto lagged = [&](std::size_t l) {
    double sum = 0.0;
    for (std::size_t k = 0; k + l < n; ++k) sum += static_cast<double>(psi[k].dot(psi[k + l]));
    return sum / static_cast<double>(n);
  };
  const double g0 = lagged(0);
  if (!(g0 > 0.0)) return 0;
  const double ln = std::log10(static_cast<double>(std::max<std::size_t>(n, 10)));
  const double threshold = 2.0 * std::sqrt(ln / static_cast<double>(n));
  const std::size_t k = std::max<std::size_t>(5, static_cast<std::size_t>(std::ceil(std::sqrt(ln))));
  std::size_t quiet = 0;
  for (std::size_t l = 1; l <= max_lag + k; ++l) {
    if (static_cast<double>(l) * static_cast<double>(n) > max_products) break;
    quiet = std::abs(lagged(l) / g0) < threshold ? quiet + 1 : 0;
    if (quiet == k) return l - k;
  }
  return std::nullopt;
}

// Flat-top kernel: 1 up to lag L, falling linearly to 0 at 2L.
double flat_top(std::size_t lag, std::size_t l1) {
  if (lag <= l1) return 1.0;
  if (lag >= 2 * l1) return 0.0;
  return static_cast<double>(2 * l1 - lag) / static_cast<double>(l1);
}

// M = sum_k s_k c_k^T with c_k = sum_l w(l) s_{k+l}: the trapezoid is (T_2L - T_L) / L with
// T_L(k) = sum_{|l|<L} (L - |l|) s_{k+l}, a box filter applied twice, so that each window
// costs O(p) whatever the bandwidth (Eq. 26a).
Matrix14d kernel_middle(const std::vector<Eigen::Matrix<float, 14, 1>>& s, std::size_t l1) {
  const auto n = static_cast<long>(s.size());
  auto at = [&](long i) -> Vector14d {
    if (i < 0 || i >= n) return Vector14d::Zero();
    return s[static_cast<std::size_t>(i)].cast<double>();
  };
  struct Triangle {
    long len;
    Vector14d u = Vector14d::Zero(), tri = Vector14d::Zero();
    std::vector<Vector14d> ring;  // u of the last len indices
    explicit Triangle(long l) : len(l), ring(static_cast<std::size_t>(l), Vector14d::Zero()) {}
  };
  const long a = static_cast<long>(l1), b = 2 * static_cast<long>(l1);
  Triangle t1(a), t2(b);
  Matrix14d m = Matrix14d::Zero();
  auto advance = [&](Triangle& t, long k) {
    // u_k = sum_{i=0}^{len-1} s_{k+i};  T(k) = sum_{i=0}^{len-1} u_{k-i}
    t.u += at(k + t.len - 1) - at(k - 1);
    const std::size_t slot = static_cast<std::size_t>(((k % t.len) + t.len) % t.len);
    t.tri += t.u - t.ring[slot];
    t.ring[slot] = t.u;
  };
  for (long k = -b; k < n; ++k) {
    advance(t1, k);
    advance(t2, k);
    if (k < 0) continue;
    const Vector14d c = (t2.tri - t1.tri) / static_cast<double>(a);
    m.noalias() += at(k) * c.transpose();
  }
  return 0.5 * (m + m.transpose());
}

// The middle implied by the residuals' pooled 3x3 autocovariance, sum_k sum_l w(l) J_k^T G(l)
// J_{k+l}: stable on short recordings, where the empirical middle has few degrees of freedom.
Matrix14d model_middle(const ScoreSeries& series, std::size_t l1) {
  const std::size_t n = series.size();
  Matrix14d m = Matrix14d::Zero();
  for (std::size_t l = 0; l < 2 * l1 && l < n; ++l) {
    Matrix3d g = Matrix3d::Zero();
    for (std::size_t k = 0; k + l < n; ++k) g.noalias() += (series.psi[k] * series.psi[k + l].transpose()).cast<double>();
    g /= static_cast<double>(n);
    Matrix14d a = Matrix14d::Zero();
    for (std::size_t k = 0; k + l < n; ++k) {
      a.noalias() += (series.jacobian[k].transpose() * g) * series.jacobian[k + l];
    }
    const double w = flat_top(l, l1);
    m += l == 0 ? Matrix14d(w * a) : Matrix14d(w * (a + a.transpose()));
  }
  return 0.5 * (m + m.transpose());
}

}  // namespace

CovarianceEstimate estimate_covariance(const ScoreSeries& series, const Matrix14d& h8, const std::vector<int>& idx,
                                       const CovarianceSettings& options) {
  CovarianceEstimate out;
  const std::size_t n = series.size();
  const auto p = static_cast<Eigen::Index>(idx.size());
  if (n < 2 || p == 0) {
    for (int i : idx) out.covariance(i, i) = std::numeric_limits<double>::infinity();
    return out;
  }
  // Bandwidth (Eq. 26b): Politis' rule on the influence's autocorrelation, at least the windows'
  // own correlation length, at most an eighth of the recording; and on recordings too long for
  // the model-based floor, at most what leaves the middle min_kernel_dof degrees of freedom
  // (n / (1 + 8L/3) for the flat-top kernel).
  const std::size_t min_lag = std::max<std::size_t>(1, options.min_lag_windows);
  std::size_t cap = n / 8;
  if (options.min_kernel_dof > 0.0 && n > options.max_model_windows) {
    const double by_dof = 3.0 / 8.0 * (static_cast<double>(n) / options.min_kernel_dof - 1.0);
    cap = std::min(cap, static_cast<std::size_t>(std::max(by_dof, 0.0)));
  }
  cap = std::max(min_lag, cap);
  // Not found (correlated beyond the cap, or beyond 2e8 products: 0.1-0.2 s): the cap.
  const std::size_t found = politis_lag(series.psi, cap, 2e8).value_or(cap);
  const std::size_t l1 = std::min(cap, std::max(min_lag, found));
  out.bandwidth_windows = l1;
  double w2 = 1.0;
  for (std::size_t l = 1; l < 2 * l1; ++l) w2 += 2.0 * flat_top(l, l1) * flat_top(l, l1);
  out.dof = static_cast<double>(n) / w2;

  // H^+ over the active parameters; directions H cannot see get infinite variance.
  const Eigen::MatrixXd h = active_block(h8, idx);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
  const double top = std::max(eig.eigenvalues()[p - 1], 0.0);
  Eigen::MatrixXd h_pinv = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd unobservable = Eigen::VectorXd::Zero(p);
  for (Eigen::Index i = 0; i < p; ++i) {
    const double l = eig.eigenvalues()[i];
    const Eigen::VectorXd v = eig.eigenvectors().col(i);
    if (l > 1e-12 * top && l > 0.0) {
      h_pinv += v * v.transpose() / l;
    } else {
      unobservable += v.cwiseAbs();
    }
  }
  // Empirical middle (Eq. 26a), corrected for the p fitted parameters (Eq. 26c).
  const Eigen::MatrixXd m_emp = active_block(kernel_middle(series.score, l1), idx);
  Eigen::MatrixXd cov = h_pinv * m_emp * h_pinv;
  const double pd = static_cast<double>(p);
  const bool short_recording = out.dof < options.model_only_dof_per_parameter * pd;
  if (!short_recording) cov *= out.dof / (out.dof - pd);
  // max(C, F) in the sense of quadratic forms, for a positive definite floor F.
  auto floor_by = [&](const Eigen::MatrixXd& f) {
    const Eigen::LLT<Eigen::MatrixXd> llt(f);
    if (llt.info() != Eigen::Success) return false;
    const Eigen::MatrixXd l = llt.matrixL();
    const Eigen::MatrixXd li = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(p, p));
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(li * (0.5 * (cov + cov.transpose())) * li.transpose());
    Eigen::VectorXd lambda = e.eigenvalues();
    const bool raised = lambda.minCoeff() < 1.0;
    lambda = lambda.cwiseMax(1.0);
    cov = l * e.eigenvectors() * lambda.asDiagonal() * e.eigenvectors().transpose() * l.transpose();
    return raised;
  };
  // The model-based covariance (Eq. 26c) on short recordings: alone while the empirical middle
  // has under model_only_dof_per_parameter degrees of freedom per parameter (it is then mostly
  // noise), as a floor under it up to model_floor_max_dof.
  if (out.dof < options.model_floor_max_dof && series.jacobian.size() == n) {
    const Eigen::MatrixXd m_model = active_block(model_middle(series, l1), idx);
    Eigen::MatrixXd c_model = h_pinv * m_model * h_pinv;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(0.5 * (c_model + c_model.transpose()));
    const double top_c = std::max(e.eigenvalues().maxCoeff(), 0.0);
    c_model = e.eigenvectors() * e.eigenvalues().cwiseMax(1e-12 * top_c).asDiagonal() * e.eigenvectors().transpose();
    if (top_c > 0.0) out.model_floor = floor_by(c_model);
  }
  // The gyro's white noise, which no kernel can telescope away (Eq. 26c).
  if (options.white_noise_floor > 0.0 && unobservable.maxCoeff() <= 1e-6) {
    floor_by(options.white_noise_floor * h_pinv);
  }
  // A kernel middle need not be positive semi-definite: clamp.
  {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(0.5 * (cov + cov.transpose()));
    cov = e.eigenvectors() * e.eigenvalues().cwiseMax(0.0).asDiagonal() * e.eigenvectors().transpose();
  }
  for (Eigen::Index i = 0; i < p; ++i) {
    for (Eigen::Index k = 0; k < p; ++k) out.covariance(idx[i], idx[k]) = cov(i, k);
    if (unobservable[i] > 1e-6) out.covariance(idx[i], idx[i]) = std::numeric_limits<double>::infinity();
  }
  return out;
}

Eigen::MatrixXd inflate_trailing_block(const Eigen::MatrixXd& c, Eigen::Index size, double factor) {
  const Eigen::Index o = c.rows() - size;
  const Eigen::LDLT<Eigen::MatrixXd> ls(c.bottomRightCorner(size, size));
  if (ls.info() != Eigen::Success || !(ls.rcond() > 0.0)) return c;
  const Eigen::MatrixXd c_os = c.topRightCorner(o, size);
  Eigen::MatrixXd out = factor * c;
  out.topLeftCorner(o, o) = c.topLeftCorner(o, o) + (factor - 1.0) * c_os * ls.solve(c_os.transpose());
  return out;
}

}  // namespace imualign
