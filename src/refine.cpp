// Gauss-Newton on SO(3) x R^3 (x clock) with a block-sandwich covariance.
// docs/math.md Eqs. (20)-(31), (37)-(39).
#include "refine.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "pipeline.h"

namespace imualign {

void rate_residual(const Vector3d& omega_marker, const Vector3d& omega_imu, const Matrix3d& r_marker_imu,
                   const Vector3d& bias, Vector3d* residual, Matrix38d* jacobian) {
  // R^T Exp(-d) w ≈ R^T w + R^T [w]x d   (Eq. 29)
  *residual = omega_imu - r_marker_imu.transpose() * omega_marker - bias;
  jacobian->setZero();
  jacobian->leftCols<3>() = -r_marker_imu.transpose() * skew(omega_marker);
  jacobian->block<3, 3>(0, 3) = -Matrix3d::Identity();
}

void increment_residual(const Quaterniond& q_gyro_increment_lin, const Matrix3d& J_increment_bias,
                        const Vector3d& bias_lin, const Vector3d& rate_start, const Vector3d& rate_end,
                        double lever_start_s, double lever_end_s, const Vector3d& phi_marker, double duration_s,
                        const Matrix3d& r_marker_imu, const Vector3d& bias, Vector3d* residual,
                        Matrix38d* jacobian) {
  const Quaterniond dq = q_gyro_increment_lin * so3_exp(J_increment_bias * (bias - bias_lin));
  const Vector3d phi_imu = so3_log(dq);
  const Vector3d u = r_marker_imu * phi_imu;
  const double inv_t = 1.0 / duration_s;
  *residual = (u - phi_marker) * inv_t;                     // Eq. (22)
  if (jacobian == nullptr) return;
  jacobian->leftCols<3>() = -skew(u) * inv_t;               // Exp(d) R phi ≈ R phi - [R phi]x d
  const Matrix3d rj = r_marker_imu * right_jacobian_inverse(phi_imu) * inv_t;
  jacobian->block<3, 3>(0, 3) = rj * J_increment_bias;
  // Moving both window ends later on the IMU clock by ds: dq -> Exp(-w_a ds) dq Exp(w_b ds)  (Eq. 39)
  const Vector3d d_start = rj * (dq.conjugate() * rate_start);
  const Vector3d d_end = -(rj * rate_end);
  jacobian->col(6) = d_start + d_end;
  jacobian->col(7) = d_start * lever_start_s + d_end * lever_end_s;
}

Vector3d shift_rotation(const Vector3d& rate, const Vector3d& rate_dot, const Vector3d& bias_change,
                        double shift_s) {
  return (rate - bias_change) * shift_s - 0.5 * shift_s * shift_s * rate_dot;
}

void Whitener::coefficients(bool continues, const Vector3d& phi_marker, double duration_s, Matrix3d* theta,
                            Matrix3d* l_inv) {
  // The window's residual holds (B u_a - A u_b) / T + v (Eq. 45).
  const Matrix3d a = right_jacobian_inverse(phi_marker) / duration_s;
  const Matrix3d b = a.transpose();
  const Matrix3d& s = noise_.orientation;
  const Matrix3d d = a * s * a.transpose() + b * s * b.transpose() + noise_.gyro;
  if (!started_) scale_ = std::sqrt(std::max(d.trace() / 3.0, 0.0)), started_ = true;
  Matrix3d v = d;
  theta->setZero();
  if (continues) {
    const Matrix3d c = -b * s * a_previous_.transpose();  // Cov(r_k, r_{k-1}), sharing u_a
    const Eigen::LDLT<Matrix3d> previous(v_);
    *theta = previous.solve(c.transpose()).transpose();  // C V^-1
    v = d - *theta * c.transpose();
  }
  v_ = 0.5 * (v + v.transpose());
  a_previous_ = a;
  const Eigen::LLT<Matrix3d> llt(v_);
  const Matrix3d l = llt.matrixL();
  *l_inv = scale_ * l.triangularView<Eigen::Lower>().solve(Matrix3d::Identity());
}

void Whitener::transform(bool continues, const Matrix3d& theta, const Matrix3d& l_inv, Vector3d* residual,
                         Matrix314d* jacobian) {
  transform_residual(continues, theta, l_inv, residual);
  if (continues) jacobian->noalias() -= theta * previous_j_;
  previous_j_ = *jacobian;
  jacobian->noalias() = l_inv * previous_j_;
}

void Whitener::transform_residual(bool continues, const Matrix3d& theta, const Matrix3d& l_inv, Vector3d* residual) {
  if (continues) *residual -= theta * previous_r_;
  previous_r_ = *residual;  // the innovation i_k, before scaling
  *residual = l_inv * previous_r_;
}

void Whitener::apply(bool continues, const Vector3d& phi_marker, double duration_s, Vector3d* residual,
                     Matrix314d* jacobian) {
  Matrix3d theta, l_inv;
  coefficients(continues, phi_marker, duration_s, &theta, &l_inv);
  transform(continues, theta, l_inv, residual, jacobian);
}

namespace {

// What the whitening needs of a window besides its residual.
struct WindowInfo {
  bool continues = false;  // starts where the previous window ended
  Vector3d phi_marker = Vector3d::Zero();
  double duration_s = 1.0;
};

// A window as one pass hands it on: its time, residual, Jacobian and what the whitening needs.
template <class Jacobian>
struct WindowItem {
  double t = 0.0;
  Vector3d res = Vector3d::Zero();
  Jacobian j = Jacobian::Zero();
  WindowInfo w;
};
// Below this many windows a pass is done on one thread (a thread costs some 50 us).
constexpr std::size_t kPipelineWindows = 4096;

// A gyro scale error S (K = I + S, symmetric) acts on a window like a bias S omega_imu:
// J_S = J_b D(omega_imu), omega_imu the window's bias-free gyro rate (Eq. 41b).
void add_scale_columns(const Vector3d& w_imu, Matrix314d* j) {
  Eigen::Matrix<double, 3, 6> d = Eigen::Matrix<double, 3, 6>::Zero();
  d(0, 0) = w_imu.x(), d(1, 1) = w_imu.y(), d(2, 2) = w_imu.z();
  d(0, 3) = w_imu.y(), d(1, 3) = w_imu.x();
  d(0, 4) = w_imu.z(), d(2, 4) = w_imu.x();
  d(1, 5) = w_imu.z(), d(2, 5) = w_imu.y();
  j->rightCols<6>() = j->middleCols<3>(3) * d;
}

// Accumulates the normal equations of one IRLS step.
struct Accumulator {
  double huber_c = 0.0;  // Huber threshold on |r| (rad/s); 0 = least squares
  std::size_t downweighted = 0;
  double plain_cost = 0.0;  // sum |r|^2, whatever the loss
  double inlier_cost = 0.0;  // sum |r|^2 within the Huber threshold
  Matrix8d h = Matrix8d::Zero();
  Vector8d g = Vector8d::Zero();
  double cost = 0.0;
  std::size_t n = 0;

  // IRLS: Huber weight w = min(1, c / |r|), cost 2 rho(|r|) (Eq. 27).
  double weight(const Vector3d& r) {
    const double norm = r.norm();
    plain_cost += norm * norm;
    ++n;
    if (huber_c > 0.0 && norm > huber_c) {
      ++downweighted;
      cost += 2.0 * huber_c * norm - huber_c * huber_c;
      return huber_c / norm;
    }
    cost += norm * norm;
    inlier_cost += norm * norm;
    return 1.0;
  }

  // Newton's Hessian of the Huber cost differs from IRLS's beyond the threshold, where the cost
  // grows with |r| alone: its curvature there is (c/|r|)(I - u u^T), u = r/|r|, not (c/|r|) I.
  // radial = sum over those windows of (c/|r|) (u^T J)^T (u^T J), so that Newton's is h - radial.
  Matrix8d radial = Matrix8d::Zero();

  void add(double, const Vector3d& r, const Matrix38d& j_in) {
    const double w = weight(r);
    g.noalias() += w * (j_in.transpose() * r);
    Matrix38d j = j_in;
    if (w < 1.0) {
      const Eigen::Matrix<double, 1, 8> uj = r.normalized().transpose() * j_in;
      radial.noalias() += w * (uj.transpose() * uj);
      j *= std::sqrt(w);
    }
    // J = [A B C] (rotation 3, bias 3, clock 2): the upper blocks of J^T J, fixed-size.
    const Matrix3d a = j.leftCols<3>();
    const Matrix3d b = j.middleCols<3>(3);
    const Eigen::Matrix<double, 3, 2> c = j.rightCols<2>();
    h.block<3, 3>(0, 0).noalias() += a.transpose().lazyProduct(a);
    h.block<3, 3>(0, 3).noalias() += a.transpose().lazyProduct(b);
    h.block<3, 3>(3, 3).noalias() += b.transpose().lazyProduct(b);
    if (c.any()) {
      h.block<3, 2>(0, 6).noalias() += a.transpose().lazyProduct(c);
      h.block<3, 2>(3, 6).noalias() += b.transpose().lazyProduct(c);
      h.block<2, 2>(6, 6).noalias() += c.transpose().lazyProduct(c);
    }
  }
  void symmetrise() { h.triangularView<Eigen::StrictlyLower>() = h.transpose(); }
};

// The last pass, at the solution: the Hessian of the Huber cost (for an outlier, rho'' acts
// only across r: W = (c/|r|)(I - r^ r^T), not the IRLS weight's (c/|r|) I), and the per-window
// influences and scores for the kernel covariance (Eq. 26).
struct CovariancePass {
  double huber_c = 0.0;
  bool keep_jacobians = false;
  bool keep_scores = true;  // false: H, g and the norms only (no covariance to estimate)
  Matrix14d h = Matrix14d::Zero();
  Vector14d g = Vector14d::Zero();
  ScoreSeries scores;
  // Per segment (Eq. 26d): the Hessian and score of each of `segments` equal stretches.
  std::size_t expected = 1, segments = 0;
  std::vector<Matrix14d> segment_h;
  std::vector<Vector14d> segment_g;
  std::vector<std::size_t> segment_n;
  std::vector<double> norms;  // |r| of every window, for the residuals' robust sigma
  void add(double, const Vector3d& r, const Matrix314d& j) {
    const double norm = r.norm();
    norms.push_back(norm);
    const std::size_t seg = segments > 0 ? std::min(segments - 1, scores.size() * segments / expected) : 0;
    if (segments > 0 && segment_h.empty()) {
      segment_h.assign(segments, Matrix14d::Zero());
      segment_g.assign(segments, Vector14d::Zero());
      segment_n.assign(segments, 0);
    }
    Matrix14d hk;
    Vector3d psi = r;
    if (huber_c > 0.0 && norm > huber_c) {
      const double w = huber_c / norm;
      const Vector3d u = r / norm;
      const Matrix3d W = w * (Matrix3d::Identity() - u * u.transpose());
      const Matrix314d wj = W * j;
      hk.noalias() = j.transpose().lazyProduct(wj);  // fixed-size, coefficient-wise: no GEMM set-up per window
      psi = w * r;
    } else {
      hk.noalias() = j.transpose().lazyProduct(j);
    }
    h += hk;
    const Vector14d gk = j.transpose() * psi;
    g += gk;
    if (segments > 0) segment_h[seg] += hk, segment_g[seg] += gk, ++segment_n[seg];
    if (keep_scores) scores.add(psi, gk, j, keep_jacobians);
  }
};

using Index = std::vector<int>;

// Dispersion of the segments' own solutions (Eq. 26d): segment b alone would move the solution
// by d_b = -H_b^+ g_b. Were the model right and the covariance C honest, d_b would scatter with
// C_b = H_b^-1 (n_b/n M) H_b^-1, M = H C H, and T = sum d_b^T C_b^-1 d_b per block would follow
// chi-squared with (B - 1) x block size degrees of freedom. When T exceeds its mean, the
// data show what the residuals' correlation did not (a rotation or bias that changes along the
// recording: mount flex, a drifting bias, a moving IMU); the block's rows and columns of C are
// then scaled so that T / dof = 1. The gyro scale's block, when it is estimated, is tested first,
// and its excess is carried into what depends on it (Eq. 26e). Returns the largest variance
// factor applied (1 = none).
double segment_dispersion(const std::vector<Matrix14d>& hs, const std::vector<Vector14d>& gs,
                          const std::vector<std::size_t>& ns, const Matrix14d& h8, const Index& idx, bool whitened,
                          Matrix14d* cov) {
  const auto p = static_cast<Eigen::Index>(idx.size());
  const Eigen::MatrixXd h = active_block(h8, idx);
  Eigen::MatrixXd c = active_block(*cov, idx);
  if (!c.allFinite()) return 1.0;
  std::size_t n = 0;
  for (std::size_t v : ns) n += v;
  struct Block {
    int first, size;  // positions in idx
    bool carried = false;  // its excess is carried into the rest (the gyro scale, Eq. 26e)
  };
  // Unwhitened, the rotation only: the bias's and offset's scores telescope over the recording
  // (the optical noise of a sample enters two windows with opposite signs), so that a segment's own
  // solution carries boundary terms the whole does not, and would fail the test for no fault.
  // Whitened (Eq. 45), nothing telescopes: the bias, and the clock, are tested too, so that a bias
  // or a clock that wanders along the recording widens their sigma.
  std::vector<Block> blocks;
  int clock = 0, scale = 0;
  for (int i : idx) clock += i == 6 || i == 7, scale += i >= 8;
  if (whitened && scale > 0) blocks.push_back({static_cast<int>(p) - scale, scale, true});
  blocks.push_back({0, 3});
  if (whitened) {
    blocks.push_back({3, 3});
    if (clock > 0) blocks.push_back({6, clock});
  }
  // The segments' solutions d_b do not depend on C; their expected scatter C_b does.
  std::vector<Eigen::VectorXd> d;
  std::vector<Eigen::MatrixXd> hi, cb;
  std::vector<double> share;
  for (std::size_t b = 0; b < hs.size(); ++b) {
    if (ns[b] < 10) continue;
    const Eigen::MatrixXd hb = active_block(hs[b], idx);
    Eigen::VectorXd gb(p);
    for (Eigen::Index i = 0; i < p; ++i) gb[i] = gs[b][idx[static_cast<std::size_t>(i)]];
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(hb);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-10)) continue;
    d.push_back(-ldlt.solve(gb));
    hi.push_back(ldlt.solve(Eigen::MatrixXd::Identity(p, p)));
    share.push_back(static_cast<double>(ns[b]) / static_cast<double>(n));
  }
  auto expected_scatter = [&] {
    const Eigen::MatrixXd m = h * c * h;
    cb.resize(d.size());
    for (std::size_t b = 0; b < d.size(); ++b) cb[b] = hi[b] * (share[b] * m) * hi[b];
  };
  expected_scatter();
  double largest = 1.0;
  for (const Block& k : blocks) {
    double t = 0.0;
    int dof = -k.size;  // the segments' mean is fixed by the whole
    for (std::size_t b = 0; b < d.size(); ++b) {
      const Eigen::LDLT<Eigen::MatrixXd> lk(cb[b].block(k.first, k.first, k.size, k.size));
      if (lk.info() != Eigen::Success) continue;
      const Eigen::VectorXd dk = d[b].segment(k.first, k.size);
      t += dk.dot(lk.solve(dk));
      dof += k.size;
    }
    if (dof < 3 * k.size) continue;
    // Whitened: whenever the segments scatter more than the covariance says, not only beyond a
    // significance level: a gate at the 99 % point let real recordings through whose halves
    // disagreed by 1.4 sigma RMS (the factor's own scatter, about sqrt(2 / dof), costs about 3-6 %
    // of sigma on data that need none). Unwhitened (the paper's fit, short recordings), whose sigma
    // errs on the large side already: beyond the 99 % point of chi-squared (Wilson-Hilferty).
    const double v = static_cast<double>(dof);
    const double gate =
        whitened ? v : v * std::pow(1.0 - 2.0 / (9.0 * v) + 2.326 * std::sqrt(2.0 / (9.0 * v)), 3.0);
    if (!(t > gate)) continue;
    const double factor = t / v;
    largest = std::max(largest, factor);
    if (k.carried) {
      // The scale's excess moves what depends on it: the blocks after it are tested against that.
      c = inflate_trailing_block(c, k.size, factor);
      expected_scatter();
      for (Eigen::Index i = 0; i < p; ++i) {
        for (Eigen::Index j = 0; j < p; ++j) (*cov)(idx[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(j)]) = c(i, j);
      }
      continue;
    }
    const double root = std::sqrt(factor);
    for (int i = 0; i < k.size; ++i) {
      const int row = idx[static_cast<std::size_t>(k.first + i)];
      cov->row(row) *= root;
      cov->col(row) *= root;
    }
  }
  return largest;
}

// Model: prepare(b, clock) may relinearise; for_each(R, b, clock, f) calls
// f(time, r, J, continues) with J's scale columns filled when model.scale_columns is set, and
// continues when the window shares its start sample with the previous window's end.
template <class Model>
RefineResult gauss_newton(Model& model, const Quaterniond& q0, const Vector3d& b0, const ClockModel& clock0,
                          const RefineSettings& options) {
  RefineResult out;
  // Every pass over the residuals: raw, or whitened (generalised least squares, Eq. 45).
  const bool whiten = options.whitening.valid();
  std::vector<Eigen::Matrix<float, 3, 6>> coefficients;  // [Theta_k | s L_k^-1] per window
  // Each window's residual and Jacobian on a second thread, everything that sums or runs on
  // in order on this one (src/pipeline.h): the same bits for any number of threads.
  const bool pipelined = options.threads > 1 && model.size() >= kPipelineWindows;
  auto for_each = [&](const Matrix3d& r, const Vector3d& bb, const ClockModel& cc, auto&& f) {
    if (!pipelined) {
      model.for_each(r, bb, cc, f);
    } else if (model.scale_columns) {
      run_pipeline<WindowItem<Matrix314d>>(
          true,
          [&](auto&& emit) {
            model.for_each(r, bb, cc, [&](double t, const Vector3d& res, const Matrix314d& j, const WindowInfo& w) {
              emit(WindowItem<Matrix314d>{t, res, j, w});
            });
          },
          [&](const WindowItem<Matrix314d>& item) { f(item.t, item.res, item.j, item.w); });
    } else {
      // Without the scale's columns (zero) the Jacobian crosses over in 8 columns, not 14.
      Matrix314d j = Matrix314d::Zero();
      run_pipeline<WindowItem<Matrix38d>>(
          true,
          [&](auto&& emit) {
            model.for_each(r, bb, cc, [&](double t, const Vector3d& res, const Matrix314d& jj, const WindowInfo& w) {
              emit(WindowItem<Matrix38d>{t, res, jj.leftCols<8>(), w});
            });
          },
          [&](const WindowItem<Matrix38d>& item) {
            j.leftCols<8>() = item.j;
            f(item.t, item.res, j, item.w);
          });
    }
  };
  // Window `at`'s whitening coefficients: computed on the first pass (the turns at the start,
  // which later passes move by a fraction of a sigma) and replayed, in single precision, on the
  // others.
  auto whitening_at = [&](Whitener* whitener, bool replay, std::size_t at, const WindowInfo& w, Matrix3d* theta,
                          Matrix3d* l_inv) {
    if (replay && at < coefficients.size()) {
      *theta = coefficients[at].leftCols<3>().cast<double>();
      *l_inv = coefficients[at].rightCols<3>().cast<double>();
      return;
    }
    whitener->coefficients(w.continues, w.phi_marker, w.duration_s, theta, l_inv);
    Eigen::Matrix<float, 3, 6> c;
    c << theta->cast<float>(), l_inv->cast<float>();
    coefficients.push_back(c);
    *theta = c.leftCols<3>().cast<double>();
    *l_inv = c.rightCols<3>().cast<double>();
  };
  auto visit = [&](const Matrix3d& r, const Vector3d& bb, const ClockModel& cc, auto&& f) {
    if (!whiten) {
      for_each(r, bb, cc, [&](double t, const Vector3d& res, const Matrix314d& j, const WindowInfo&) { f(t, res, j); });
      return;
    }
    // The coefficients depend on the noise model and the windows' turns only (whitening_at).
    Whitener whitener(options.whitening);
    const bool replay = !coefficients.empty();
    if (!replay) coefficients.reserve(model.size());
    std::size_t at = 0;
    for_each(r, bb, cc, [&](double t, Vector3d res, Matrix314d j, const WindowInfo& w) {
      Matrix3d theta, l_inv;
      whitening_at(&whitener, replay, at++, w, &theta, &l_inv);
      whitener.transform(w.continues, theta, l_inv, &res, &j);
      f(t, res, j);
    });
  };
  // The residuals' norms alone (no Jacobian), whitened as visit() would: for the robust sigma.
  auto visit_norms = [&](const Matrix3d& r, const Vector3d& bb, const ClockModel& cc, std::vector<double>* norms) {
    if (!whiten) {
      model.for_each_residual(r, bb, cc, [&](const Vector3d& res, const WindowInfo&) { norms->push_back(res.norm()); });
      return;
    }
    Whitener whitener(options.whitening);
    const bool replay = !coefficients.empty();
    if (!replay) coefficients.reserve(model.size());
    std::size_t at = 0;
    // The residuals on a second thread, the coefficients (the first pass's larger part: two
    // 3x3 factorisations a window) in order on this one, as in visit().
    struct Residual {
      Vector3d res;
      WindowInfo w;
    };
    run_pipeline<Residual>(
        pipelined, [&](auto&& emit) { model.for_each_residual(r, bb, cc, [&](const Vector3d& res, const WindowInfo& w) { emit(Residual{res, w}); }); },
        [&](const Residual& item) {
          Matrix3d theta, l_inv;
          whitening_at(&whitener, replay, at++, item.w, &theta, &l_inv);
          Vector3d res = item.res;
          whitener.transform_residual(item.w.continues, theta, l_inv, &res);
          norms->push_back(res.norm());
        });
  };
  Index idx = {0, 1, 2, 3, 4, 5};
  if (options.estimate_offset) idx.push_back(6);
  if (options.estimate_drift) idx.push_back(7);
  Quaterniond q = canonical(q0.normalized());
  Vector3d b = b0;
  ClockModel clock = clock0;
  // The robust sigma, once, from the starting residuals.
  double huber_c = 0.0;
  if (options.huber_threshold > 0.0) {
    double sigma = options.residual_sigma_rad_s;
    if (!(sigma > 0.0)) {
      model.prepare(b, clock);
      std::vector<double> norms;
      norms.reserve(model.size());
      visit_norms(q.toRotationMatrix(), b, clock, &norms);
      if (!norms.empty()) {
        auto mid = norms.begin() + static_cast<std::ptrdiff_t>(norms.size() / 2);
        std::nth_element(norms.begin(), mid, norms.end());
        sigma = *mid / 1.538;
      }
    }
    out.residual_sigma_rad_s = sigma;
    huber_c = options.huber_threshold * sigma;
  }
  auto linearise = [&](const Quaterniond& qq, const Vector3d& bb, const ClockModel& cc) {
    Accumulator acc{huber_c};
    model.prepare(bb, cc);
    const Matrix3d r = qq.toRotationMatrix();
    visit(r, bb, cc, [&](double t, const Vector3d& res, const Matrix314d& j) { acc.add(t, res, j.leftCols<8>()); });
    acc.symmetrise();
    return acc;
  };
  // The last pass's accumulator (H, g, the scores for the kernel covariance, Eq. 26).
  auto covariance_pass = [&](std::size_t expected) {
    CovariancePass pass;
    pass.huber_c = huber_c;
    pass.keep_scores = options.with_covariance;
    pass.keep_jacobians = options.with_covariance && expected <= options.covariance.max_model_windows;
    pass.expected = std::max<std::size_t>(expected, 1);
    pass.segments = options.with_covariance ? options.covariance.segments : 0;
    pass.norms.reserve(expected);
    if (pass.keep_scores) {
      pass.scores.score.reserve(expected);
      pass.scores.psi.reserve(expected);
      if (pass.keep_jacobians) pass.scores.jacobian.reserve(expected);
    }
    return pass;
  };
  // A trial step that is likely the last (Newton's steps shrink quadratically: after one under
  // half a sigma, the next was under 1e-2 sigma on every recording tried) is linearised together
  // with the last pass's accumulator: when the step from there is within the tolerance, the fit
  // stops there, and the pass that would only have confirmed it is saved.
  std::optional<CovariancePass> last_pass;  // at (q, b, clock) when set
  // The last pass at (qq, bb, cc) into last_pass, and the trial's normal equations into *also.
  auto last_pass_at = [&](const Quaterniond& qq, const Vector3d& bb, const ClockModel& cc, std::size_t expected,
                          Accumulator* also) {
    last_pass = covariance_pass(expected);
    model.prepare(bb, cc);
    model.scale_columns = true;
    visit(qq.toRotationMatrix(), bb, cc, [&](double t, const Vector3d& res, const Matrix314d& j) {
      if (also != nullptr) also->add(t, res, j.leftCols<8>());
      last_pass->add(t, res, j);
    });
    model.scale_columns = false;
    if (also != nullptr) also->symmetrise();
  };
  Accumulator acc{huber_c};
  if (options.evaluate_only && !options.with_covariance) {
    last_pass_at(q, b, clock, model.size(), &acc);  // the start's figures and information, in one pass
  } else {
    acc = linearise(q, b, clock);
  }
  if (acc.n < idx.size()) {
    out.message = "fewer residuals than parameters";
    out.q_marker_imu = q;
    out.gyro_bias_rad_s = b;
    out.clock = clock;
    return out;
  }
  double lambda = 0.0;
  for (int it = 0; it < (options.evaluate_only ? 0 : options.max_iterations); ++it) {
    out.iterations = it + 1;
    Eigen::MatrixXd a = active_block(acc.h, idx);
    Eigen::VectorXd g(idx.size());
    for (std::size_t i = 0; i < idx.size(); ++i) g[static_cast<Eigen::Index>(i)] = acc.g[idx[i]];
    const double scale = a.diagonal().maxCoeff();
    a.diagonal().array() += lambda * a.diagonal().array() + 1e-14 * scale;
    const auto ldlt = a.ldlt();
    Eigen::VectorXd reduced = ldlt.solve(-g);  // (J^T J) d = -J^T r  (Eq. 31, with J^T)
    // Each parameter's 1-sigma, sigma^2 (J^T J)^-1, for the relative stopping rule.
    const double sigma2 = acc.plain_cost / std::max(1.0, 3.0 * static_cast<double>(acc.n) - static_cast<double>(idx.size()));
    const Eigen::VectorXd std_dev =
        (sigma2 * ldlt.solve(Eigen::MatrixXd::Identity(a.rows(), a.cols())).diagonal()).cwiseMax(0.0).cwiseSqrt();
    // Within a few sigma of the solution (the outliers then stay the same) Newton's step on the
    // Huber cost, which converges quadratically where IRLS leaves a fraction of the step each time;
    // IRLS's, which never loses a direction, further out and under Levenberg-Marquardt damping.
    if (lambda == 0.0 && acc.downweighted > 0 && reduced.allFinite() &&
        (reduced.array().abs() < 3.0 * std_dev.array()).all()) {
      Eigen::MatrixXd newton = active_block(Matrix8d(acc.h - acc.radial), idx);
      newton.diagonal().array() += 1e-14 * scale;
      const auto ln = newton.ldlt();
      if (ln.info() == Eigen::Success && ln.isPositive()) {
        const Eigen::VectorXd step_newton = ln.solve(-g);
        if (step_newton.allFinite()) reduced = step_newton;
      }
    }
    if (!reduced.allFinite()) {
      out.message = "the normal equations could not be solved";
      break;
    }
    Vector8d step = Vector8d::Zero();
    for (std::size_t i = 0; i < idx.size(); ++i) step[idx[i]] = reduced[static_cast<Eigen::Index>(i)];
    const Quaterniond q_new = canonical(so3_exp(step.head<3>()) * q).normalized();
    const Vector3d b_new = b + step.segment<3>(3);
    ClockModel clock_new = clock;
    clock_new.offset_s += step[6];
    clock_new.drift += step[7];
    bool small = true;
    double largest_step = 0.0;  // in sigmas
    for (std::size_t i = 0; i < idx.size(); ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      small = small && std::abs(reduced[ii]) <= std::max(options.step_tolerance,
                                                        options.relative_step_tolerance * std_dev[ii]);
      largest_step = std::max(largest_step, std::abs(reduced[ii]) / std::max(std_dev[ii], 1e-300));
    }
    if (small) {
      // Converged: the linearisation one tolerance-sized step away is the same to ~1e-11, so
      // keep it for the covariance rather than pay another pass over the data. Where the last
      // pass was made here, the fit stays here (the step is under the tolerance).
      if (!last_pass) {
        q = q_new;
        b = b_new;
        clock = clock_new;
      }
      out.converged = true;
      break;
    }
    const bool likely_last = lambda == 0.0 && largest_step <= 0.5;
    last_pass.reset();
    Accumulator trial{huber_c};
    if (likely_last) {
      last_pass_at(q_new, b_new, clock_new, acc.n, &trial);
    } else {
      trial = linearise(q_new, b_new, clock_new);
    }
    if (trial.cost <= acc.cost * (1.0 + 1e-12)) {
      // A flat valley (weakly excited axis): the cost no longer changes although steps do.
      const bool stalled = acc.cost - trial.cost <= 1e-14 * acc.cost;
      q = q_new;
      b = b_new;
      clock = clock_new;
      acc = trial;
      lambda = lambda > 0.0 ? lambda * 0.1 : 0.0;
      if (lambda < 1e-9) lambda = 0.0;
      if (stalled) {
        out.converged = true;
        break;
      }
    } else {
      last_pass.reset();  // made at a point not taken
      lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6;  // Levenberg-Marquardt fallback
      if (lambda > 1e6) {
        out.converged = true;  // no descent direction left: at a minimum to rounding
        break;
      }
    }
  }
  out.q_marker_imu = q;
  out.gyro_bias_rad_s = b;
  out.clock = clock;
  out.residuals = acc.n;
  out.downweighted = acc.downweighted;
  out.robust_cost = acc.cost / static_cast<double>(acc.n);
  out.residual_rms_rad_s = std::sqrt(acc.plain_cost / (3.0 * static_cast<double>(acc.n)));
  const auto inliers = static_cast<double>(acc.n - acc.downweighted);
  out.inlier_rms_rad_s = inliers > 0.0 ? std::sqrt(acc.inlier_cost / (3.0 * inliers)) : 0.0;
  {
    if (!last_pass) last_pass_at(q, b, clock, acc.n, nullptr);
    CovariancePass& pass = *last_pass;
    // The covariance's parameters: the fitted ones, and the gyro scale when it is estimated.
    Index cov_idx = idx;
    if (options.scale_in_covariance) {
      for (int i = 8; i < kFullParameters; ++i) cov_idx.push_back(i);
    }
    const Matrix14d h_all = pass.h;
    out.scale_information = h_all.block<6, 6>(8, 8);
    out.scale_score = pass.g.tail<6>();
    out.scale_cross_information = h_all.block<8, 6>(0, 8);
    for (int i = 0; i < 8; ++i) {
      if (std::find(idx.begin(), idx.end(), i) == idx.end()) out.scale_cross_information.row(i).setZero();
    }
    for (int i = 0; i < kFullParameters; ++i) {
      if (std::find(cov_idx.begin(), cov_idx.end(), i) == cov_idx.end()) pass.h.row(i).setZero(), pass.h.col(i).setZero();
    }
    out.information = pass.h.topLeftCorner<8, 8>();
    if (!pass.norms.empty()) {
      auto mid = pass.norms.begin() + static_cast<std::ptrdiff_t>(pass.norms.size() / 2);
      std::nth_element(pass.norms.begin(), mid, pass.norms.end());
      out.final_sigma_rad_s = *mid / 1.538;
    }
    if (!options.with_covariance) {
      out.covariance_estimate.covariance.setConstant(std::numeric_limits<double>::quiet_NaN());
    } else {
      out.covariance_estimate = estimate_covariance(pass.scores, pass.h, cov_idx, options.covariance_settings());
    }
    if (pass.segments > 1 && pass.scores.size() == pass.expected) {  // segments: 0 without covariance
      out.covariance_estimate.dispersion = segment_dispersion(pass.segment_h, pass.segment_g, pass.segment_n, pass.h,
                                                              cov_idx, whiten, &out.covariance_estimate.covariance);
    }
    out.covariance_full = out.covariance_estimate.covariance;
    out.covariance = out.covariance_full.topLeftCorner<8, 8>();
  }
  if (!out.converged && out.message.empty() && !options.evaluate_only) {
    out.message = "no convergence within " + std::to_string(options.max_iterations) + " iterations";
  }
  return out;
}

struct RateModel {
  const std::vector<Vector3d>& wm;
  const std::vector<Vector3d>& wi;
  const std::vector<double>& t;
  bool scale_columns = false;
  std::size_t size() const { return wm.size(); }
  void prepare(const Vector3d&, const ClockModel&) {}
  template <class F>
  void for_each(const Matrix3d& r, const Vector3d& b, const ClockModel&, F&& f) const {
    Vector3d res;
    Matrix38d j8;
    Matrix314d j = Matrix314d::Zero();
    for (std::size_t k = 0; k < wm.size(); ++k) {
      rate_residual(wm[k], wi[k], r, b, &res, &j8);
      j.leftCols<8>() = j8;
      if (scale_columns) add_scale_columns(wi[k] - b, &j);
      f(t[k], res, j, WindowInfo{});
    }
  }
  template <class F>
  void for_each_residual(const Matrix3d& r, const Vector3d& b, const ClockModel& c, F&& f) const {
    for_each(r, b, c, [&](double, const Vector3d& res, const Matrix314d&, const WindowInfo& w) { f(res, w); });
  }
};

// A window beyond 5.5 of its own sigmas under the noise model (Eq. 45): r^T D^-1 r with
// D = A S A^T + B S B^T + gyro, A = J_r^-1(phi) / T (a), B = A^T, so that the test does not depend
// on how the marker axes are laid.
bool beyond_own_noise(const Vector3d& r, const Matrix3d& a, const IncrementNoise& noise) {
  const Matrix3d d = a * noise.orientation * a.transpose() + a.transpose() * noise.orientation * a + noise.gyro;
  return r.dot(d.ldlt().solve(r)) > 5.5 * 5.5;
}

// The same test, first against a bound that needs no factorisation: the singular values of
// J_r^-1(phi) are 1 and (theta/2) / sin(theta/2) >= 1, so that lambda_min(D) >= 2 lambda_min(S) / T^2
// + lambda_min(gyro), and r^T D^-1 r <= |r|^2 / lambda_min(D). Nearly every window lies well
// within it (5.5 sigma); the others get the full test, so that the answer is the same.
struct OwnNoiseTest {
  const IncrementNoise& noise;
  double s_min = 0.0, g_min = 0.0;
  explicit OwnNoiseTest(const IncrementNoise& n) : noise(n) {
    s_min = std::max(Eigen::SelfAdjointEigenSolver<Matrix3d>(n.orientation, Eigen::EigenvaluesOnly).eigenvalues()[0], 0.0);
    g_min = std::max(Eigen::SelfAdjointEigenSolver<Matrix3d>(n.gyro, Eigen::EigenvaluesOnly).eigenvalues()[0], 0.0);
  }
  // a(): J_r^-1(phi) / T, formed only where the bound does not decide.
  template <class A>
  bool beyond(const Vector3d& r, double duration_s, A&& a) const {
    const double bound = 2.0 * s_min / (duration_s * duration_s) + g_min;
    if (r.squaredNorm() <= 0.9 * 5.5 * 5.5 * bound) return false;  // 0.9: rounding in J_r^-1's singular values
    return beyond_own_noise(r, a(), noise);
  }
};

// Gives a lent integration back to its owner on every way out of the function that borrowed it.
struct GiveBack {
  GyroPrefix* to;
  GyroPrefix& from;
  ~GiveBack() { *to = std::move(from); }
};

// A fit takes over an earlier fit's integration only where it starts within this of the clock it
// was integrated at (s). A fit corrects its integration by the clock's shift to second order
// (Eq. 38), and re-integrates beyond 2 ms while it iterates; but its solution keeps the error of
// the correction from where it last integrated: on rich simulated motion a fit whose integration
// lay 0.1 / 0.5 / 1 / 1.9 ms from its solution put the offset 0.01 / 0.26 / 3.9 / 12 us off
// (sigma some 6 us on a minute). Every fit whose result is reported therefore integrates within
// this of where it starts, which is within microseconds of where it ends.
constexpr double kTakeOverShift_s = 1e-4;

struct IncrementModel {
  const ImuSeries& imu;
  const OrientationSeries& orientation;
  const RateSeries& windows;
  GyroPrefix prefix;
  ClockModel clock_lin;  // the clock the prefix was integrated with
  GyroIntegrationOptions gyro_options;
  std::vector<unsigned char> use;  // windows in the fit, fixed at the start
  bool scale_columns = false;
  std::vector<double> breakpoints;  // the optical samples on the IMU clock, reused by prepare()
  std::vector<std::pair<std::size_t, std::size_t>> spans;  // the windows' samples, when integrated alone

  IncrementModel(const ImuSeries& imu_, const OrientationSeries& orientation_, const RateSeries& windows_,
                 GyroPrefix prefix_, const ClockModel& clock, const GyroIntegrationOptions& gyro, double margin_s)
      : imu(imu_), orientation(orientation_), windows(windows_), prefix(std::move(prefix_)), clock_lin(clock),
        gyro_options(gyro), use(windows_.size(), 0) {
    // A prefix that an earlier fit integrated: corrected from the clock it was integrated at, and
    // integrated afresh unless it covers every breakpoint of these gyro samples and this fit
    // starts within kTakeOverShift_s of that clock.
    if (prefix.source.gyro != nullptr) {
      ClockModel source = clock;
      source.offset_s = prefix.source.offset_s;
      source.drift = prefix.source.drift;
      const bool ours = prefix.source.gyro == imu.gyro_imu_rad_s.data() && prefix.source.whole &&
                        prefix.p.size() == orientation.size() &&
                        prefix.source.reference_time_s == clock.reference_time_s;
      clock_lin = source;
      if (!ours || max_shift_change(clock) > kTakeOverShift_s) {
        clock_lin = clock;
        prefix.has_jacobians = false;
      }
    }
    // One without a breakpoint per optical sample (given away before): its stretches, afresh.
    if (prefix.stretch.size() != orientation.size()) {
      set_breakpoints(clock);
      integrate_gyro_spans_into(imu, breakpoints, {}, Vector3d::Zero(), gyro_options, false, &prefix);
      prefix.has_jacobians = false;
      prefix.source = {};
    }
    // A window is used when both its ends lie inside one gyro stretch, margin_s from its ends,
    // so that the set stays the same while the clock is refined.
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const int s = prefix.stretch[windows.index_start[k]];
      if (s < 0 || s != prefix.stretch[windows.index_end[k]]) continue;
      const auto& span = prefix.stretch_span_s[static_cast<std::size_t>(s)];
      use[k] = clock.imu_time(windows.t_start_s[k]) >= span.first + margin_s &&
               clock.imu_time(windows.t_end_s[k]) <= span.second - margin_s;
    }
    // Windows that neither overlap nor touch (every k-th of a series, a screen or a first fit)
    // and cover under three quarters of the optical samples: the gyro is integrated over them
    // alone (an hour's first fits on every 35th rate window: 60 %).
    std::size_t covered = 0, previous_end = 0;
    bool disjoint = true;
    for (std::size_t k = 0; k < windows.size() && disjoint; ++k) {
      if (!use[k]) continue;
      const std::size_t a = windows.index_start[k], e = windows.index_end[k];
      disjoint = (spans.empty() || a > previous_end) && e >= a;
      spans.emplace_back(a, e);
      covered += e - a + 1;
      previous_end = e;
    }
    if (!disjoint || 4 * covered >= 3 * orientation.size()) spans.clear();
  }

  // Whitened fit: windows far out (beyond 5.5 robust sigmas per axis, in the normalised norm)
  // leave the fit, and their runs restart after them. A spike in one optical sample makes both
  // windows that share it large with opposite signs; whitened, one of them would carry it into
  // the innovations of the windows after it (Eq. 45).
  std::size_t exclude_outliers(const Matrix3d& r, const Vector3d& b, const ClockModel& c, const IncrementNoise& noise) {
    // Against the window's own noise model (Eq. 45), D = A S A^T + B S B^T + gyro, so that the test
    // does not depend on how the marker axes are laid.
    std::size_t excluded = 0;
    const OwnNoiseTest test(noise);
    visit_windows<false>(r, b, c, [&](std::size_t k, double, const Vector3d& res, const Matrix314d&, const WindowInfo& w) {
      if (test.beyond(res, w.duration_s, [&] { return Matrix3d(right_jacobian_inverse(w.phi_marker) / w.duration_s); })) {
        use[k] = 0, ++excluded;
      }
    });
    return excluded;
  }
  // The same, with the windows the noise measurement found (at the same parameters).
  std::size_t exclude(const std::vector<std::size_t>& outliers) {
    std::size_t excluded = 0;
    for (std::size_t k : outliers) excluded += use[k], use[k] = 0;
    return excluded;
  }

  std::size_t size() const { return windows.size(); }

  // The optical samples on the IMU clock c.
  void set_breakpoints(const ClockModel& c) {
    breakpoints.resize(orientation.size());
    for (std::size_t i = 0; i < orientation.size(); ++i) breakpoints[i] = c.imu_time(orientation.time_s[i]);
  }

  double max_shift_change(const ClockModel& c) const {
    const double lever = std::max(std::abs(orientation.time_s.front() - c.reference_time_s),
                                  std::abs(orientation.time_s.back() - c.reference_time_s));
    return std::abs(c.offset_s - clock_lin.offset_s) + std::abs(c.drift - clock_lin.drift) * lever;
  }

  void prepare(const Vector3d& b, const ClockModel& c) {
    // First-order bias correction errs by about T |db|^2, the second-order clock shift by
    // |w'''| ds^3 / 6: re-integrate beyond 1e-3 rad/s or 2 ms, where those are 1e-7 rad (T = 0.1 s)
    // and 5e-6 rad (rich motion up to 1.6 Hz), far below any window's noise. (Until December 2026:
    // 1e-4 rad/s and 0.2 ms, which on an hour of gait re-integrated 3.6 million samples 24 times.)
    if (prefix.has_jacobians && (b - prefix.bias_rad_s).norm() <= 1e-3 && max_shift_change(c) <= 2e-3) return;
    set_breakpoints(c);
    integrate_gyro_spans_into(imu, breakpoints, spans, b, gyro_options, true, &prefix);  // in its own memory
    clock_lin = c;
    prefix.source = {imu.gyro_imu_rad_s.data(), c.offset_s, c.drift, c.reference_time_s, spans.empty()};
  }

  template <class F>
  void for_each(const Matrix3d& r, const Vector3d& b, const ClockModel& c, F&& f) const {
    visit_windows(r, b, c, [&](std::size_t, double t, const Vector3d& res, const Matrix314d& j, const WindowInfo& w) {
      f(t, res, j, w);
    });
  }
  // The residuals alone (no Jacobian): f(residual, window).
  template <class F>
  void for_each_residual(const Matrix3d& r, const Vector3d& b, const ClockModel& c, F&& f) const {
    visit_windows<false>(r, b, c, [&](std::size_t, double, const Vector3d& res, const Matrix314d&, const WindowInfo& w) {
      f(res, w);
    });
  }
  template <bool kJacobian = true, class F>
  void visit_windows(const Matrix3d& r, const Vector3d& b, const ClockModel& c, F&& f) const {
    Vector3d res;
    Matrix38d j8;
    Matrix314d j = Matrix314d::Zero();
    Quaterniond dq;
    Matrix3d jb;
    const Vector3d db = b - prefix.bias_rad_s;
    std::size_t previous_end = std::numeric_limits<std::size_t>::max();
    auto shift_change = [&](double t) {
      return (c.offset_s - clock_lin.offset_s) + (c.drift - clock_lin.drift) * (t - c.reference_time_s);
    };
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const std::size_t a = windows.index_start[k];
      const std::size_t e = windows.index_end[k];
      if (!use[k] || !gyro_increment(prefix, a, e, &dq, &jb)) {
        previous_end = std::numeric_limits<std::size_t>::max();
        continue;
      }
      const double ta = windows.t_start_s[k], tb = windows.t_end_s[k];
      const double sa = shift_change(ta), sb = shift_change(tb);
      // The ends moved earlier on the IMU clock by sa, sb since integration (Eq. 38).
      if (sa != 0.0 || sb != 0.0) {
        dq = so3_exp(shift_rotation(prefix.rate[a], prefix.rate_dot[a], db, sa)) * dq *
             so3_exp(-shift_rotation(prefix.rate[e], prefix.rate_dot[e], db, sb));
      }
      const Vector3d rate_a = prefix.rate[a] - db - prefix.rate_dot[a] * sa;
      const Vector3d rate_b = prefix.rate[e] - db - prefix.rate_dot[e] * sb;
      const double duration = tb - ta;
      const Vector3d phi_marker = windows.omega_marker_rad_s[k] * duration;
      increment_residual(dq, jb, prefix.bias_rad_s, rate_a, rate_b, ta - c.reference_time_s,
                         tb - c.reference_time_s, phi_marker, duration, r, b, &res, kJacobian ? &j8 : nullptr);
      if constexpr (kJacobian) j.leftCols<8>() = j8;
      if (kJacobian && scale_columns) {
        // The window's gyro rate: J_theta = -[R phi_imu]x / T.
        const Matrix3d jt = -j8.leftCols<3>();
        add_scale_columns(r.transpose() * Vector3d(jt(2, 1), jt(0, 2), jt(1, 0)), &j);
      }
      // The turn over the window as the gyro sees it (R Log(gyro increment) = r T + phi_marker): the
      // noise model's coefficients (Eq. 45) must not carry the optical noise they describe.
      f(k, windows.time_s[k], res, j, WindowInfo{a == previous_end, res * duration + phi_marker, duration});
      previous_end = e;
    }
  }
};

}  // namespace

IncrementNoise measure_increment_noise(const ImuSeries& imu, const OrientationSeries& orientation,
                                       const RateSeries& increments, const ClockModel& clock, GyroPrefix* prefix,
                                       const Quaterniond& q_marker_imu, const Vector3d& gyro_bias, double gyro_floor,
                                       const GyroIntegrationOptions& gyro_options) {
  IncrementNoise noise;
  IncrementModel model(imu, orientation, increments, std::move(*prefix), clock, gyro_options, 0.0);
  model.prepare(gyro_bias, clock);
  const GiveBack give_back{prefix, model.prefix};
  std::vector<Vector3d> r;
  std::vector<WindowInfo> info;
  std::vector<std::size_t> index;
  r.reserve(increments.size());
  info.reserve(increments.size());
  index.reserve(increments.size());
  model.visit_windows<false>(q_marker_imu.toRotationMatrix(), gyro_bias, clock,
                      [&](std::size_t k, double, const Vector3d& res, const Matrix314d&, const WindowInfo& w) {
                        r.push_back(res);
                        info.push_back(w);
                        index.push_back(k);
                      });
  const std::size_t n = r.size();
  if (n < 20) return noise;
  // Outliers (spikes): beyond 5.5 robust sigmas per axis in the normalised norm.
  Vector3d sd;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> v(n);
    for (std::size_t k = 0; k < n; ++k) v[k] = r[k][axis];
    auto mid = v.begin() + static_cast<std::ptrdiff_t>(n / 2);
    std::nth_element(v.begin(), mid, v.end());
    const double median = *mid;
    for (double& x : v) x = std::abs(x - median);
    std::nth_element(v.begin(), mid, v.end());
    sd[axis] = std::max(1.4826 * *mid, 1e-300);
  }
  std::vector<unsigned char> in(n);
  for (std::size_t k = 0; k < n; ++k) in[k] = r[k].cwiseQuotient(sd).norm() <= 5.5;
  auto clamp = [](const Matrix3d& m, double floor) {
    const Eigen::SelfAdjointEigenSolver<Matrix3d> e(0.5 * (m + m.transpose()));
    return Matrix3d(e.eigenvectors() * e.eigenvalues().cwiseMax(floor).asDiagonal() * e.eigenvectors().transpose());
  };
  // Orientation noise: neighbours share a sample, Cov(r_k, r_{k-1}) T_k T_{k-1} = -B_k S A_{k-1}^T,
  // which is -S to first order in phi (the first-order terms are antisymmetric).
  Matrix3d g1 = Matrix3d::Zero();
  std::size_t n1 = 0, n0 = 0;
  for (std::size_t k = 1; k < n; ++k) {
    n0 += in[k];
    if (!info[k].continues || !in[k] || !in[k - 1]) continue;
    g1.noalias() += r[k] * r[k - 1].transpose() * (info[k].duration_s * info[k - 1].duration_s);
    ++n1;
  }
  if (n1 < 10) return noise;
  noise.orientation = clamp(-g1 / static_cast<double>(n1), 0.0);
  // The gyro's share is a small difference of large numbers at lag 0 (the optical noise
  // dominates a window between two samples). It is measured where it is not small: the sum of
  // L consecutive residuals holds the orientation noise of its two end samples, plus what the
  // turn between samples keeps from telescoping (c_j S c_j^T per shared sample j,
  // c_j = B_j / T_j - A_{j-1} / T_{j-1}), plus L times the gyro share and anything else that
  // accumulates (a wandering bias). The gyro share g I is the one that makes the median of the
  // sums' Mahalanobis distances that of chi-squared with 3 degrees of freedom (2.366), so that a
  // spike, which leaves a few sums far out, does not decide it. L: twice the whitening's memory.
  // Never below the floor (the white noise the gyro shows).
  const Matrix3d& sig = noise.orientation;
  std::vector<Vector3d> sum_r(n + 1, Vector3d::Zero());
  std::vector<Matrix3d> sum_p(n + 1, Matrix3d::Zero());
  // A_k = J_r^-1(phi_k) / T_k, once per window; a sum's end terms B S B^T (B = A^T, at its first
  // window) and A S A^T (at its last) are formed where a sum needs them.
  std::vector<Matrix3d> a_k(n);
  std::vector<std::size_t> run_start(n, 0);
  Matrix3d p_mean = Matrix3d::Zero();
  std::size_t p_count = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Matrix3d a = right_jacobian_inverse(info[k].phi_marker) / info[k].duration_s;
    a_k[k] = a;
    const Matrix3d b = a.transpose();
    Matrix3d p = Matrix3d::Zero();
    if (k > 0 && info[k].continues) {
      const Matrix3d& a_prev = a_k[k - 1];
      const Matrix3d c = b - a_prev;
      p = c * sig * c.transpose();
      p_mean += p;
      ++p_count;
    }
    run_start[k] = k > 0 && info[k].continues ? run_start[k - 1] : k;
    sum_r[k + 1] = sum_r[k] + r[k];
    sum_p[k + 1] = sum_p[k] + p;
  }
  if (p_count > 0) p_mean /= static_cast<double>(p_count);
  const double t0 = info[n / 2].duration_s;
  // Second order in the orientation noise, Log(Exp(-u_a) Exp(u_b)) = u_b - u_a - u_a x u_b / 2: the
  // cross product does not telescope, and is white with covariance s^4 / 2 per axis (isotropic
  // s^2 = tr S / 3). It matters where the whitening's memory is long and the optical noise large.
  const double s2 = sig.trace() / 3.0;
  const double second_order = 0.5 * s2 * s2 / (t0 * t0);
  const double floor = std::max({gyro_floor + second_order, 1e-6 * s2 / (t0 * t0), 1e-30});
  double g = floor;
  for (int round = 0; round < 2; ++round) {
    const double memory = std::sqrt(sig.trace() / (t0 * t0) / (3.0 * g + p_mean.trace()));
    const auto l = static_cast<std::size_t>(std::clamp(2.0 * memory, 1.0, static_cast<double>(n) / 20.0));
    // Overlapping sums, every stride-th (neighbours a few windows apart are nearly the same sum).
    const std::size_t stride = std::max<std::size_t>(1, std::min(l / 4, n / 50000));
    std::vector<Vector3d> sums;
    sums.reserve(n / stride + 1);
    Matrix3d predicted = Matrix3d::Zero();
    for (std::size_t k = l - 1; k < n; k += stride) {
      const std::size_t first = k + 1 - l;
      if (run_start[k] > first) continue;  // the sum must lie in one run
      sums.push_back(sum_r[k + 1] - sum_r[first]);
      const Matrix3d b = a_k[first].transpose();
      const Matrix3d start_term = b * sig * b.transpose();
      const Matrix3d end_term = a_k[k] * sig * a_k[k].transpose();
      predicted += start_term + end_term + (sum_p[k + 1] - sum_p[first + 1]);
    }
    if (sums.size() * stride < 10 * l) break;
    predicted /= static_cast<double>(sums.size());
    const Eigen::SelfAdjointEigenSolver<Matrix3d> e(0.5 * (predicted + predicted.transpose()));
    std::vector<Vector3d> y(sums.size());
    for (std::size_t i = 0; i < sums.size(); ++i) y[i] = (e.eigenvectors().transpose() * sums[i]).cwiseAbs2();
    const Vector3d lambda = e.eigenvalues().cwiseMax(0.0);
    const double ll = static_cast<double>(l);
    auto median_distance = [&](double gyro) {
      std::vector<double> d(y.size());
      const Vector3d inv = (lambda + Vector3d::Constant(ll * gyro)).cwiseInverse();
      for (std::size_t i = 0; i < y.size(); ++i) d[i] = y[i].dot(inv);
      auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
      std::nth_element(d.begin(), mid, d.end());
      return *mid;
    };
    if (!(median_distance(floor) > 2.366)) {
      g = floor;
      continue;
    }
    double lo = floor, hi = std::max(floor, lambda.maxCoeff() / ll);
    while (median_distance(hi) > 2.366 && hi < 1e12) hi *= 4.0;
    // To 1e-4 of g (its own scatter, sqrt(2 L / count), is a per cent or more): some 16 halvings
    // of the bracket's logarithm instead of 40.
    for (int it = 0; it < 40 && hi > lo * (1.0 + 1e-4); ++it) {
      const double m = std::sqrt(lo * hi);
      (median_distance(m) > 2.366 ? lo : hi) = m;
    }
    // Kept only where the growth stands out of what the sums' scatter (about count / L independent
    // sums) and the orientation noise's own error (its lag-1 estimate, from n1 pairs) allow.
    const double found = std::sqrt(lo * hi);
    const double se = lambda.sum() * (std::sqrt(2.0 * ll / static_cast<double>(sums.size() * stride)) +
                                      2.0 / std::sqrt(static_cast<double>(n1)));
    g = 3.0 * ll * (found - floor) > 3.0 * se ? found : floor;
  }
  noise.gyro = g * Matrix3d::Identity();
  noise.windows = n0;
  // The windows a whitened fit from here leaves out (IncrementModel::exclude_outliers, the same test).
  const OwnNoiseTest test(noise);
  for (std::size_t k = 0; k < n; ++k) {
    if (test.beyond(r[k], info[k].duration_s, [&]() -> const Matrix3d& { return a_k[k]; })) noise.outliers.push_back(index[k]);
  }
  noise.measured_at.known = true;
  noise.measured_at.gyro = imu.gyro_imu_rad_s.data();
  noise.measured_at.windows = increments.size();
  noise.measured_at.q_marker_imu = q_marker_imu;
  noise.measured_at.gyro_bias_rad_s = gyro_bias;
  noise.measured_at.offset_s = clock.offset_s;
  noise.measured_at.drift = clock.drift;
  return noise;
}

RefineResult refine_rates(const std::vector<Vector3d>& omega_marker_rad_s,
                          const std::vector<Vector3d>& omega_imu_rad_s, const std::vector<double>& time_s,
                          const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                          const RefineSettings& options) {
  RateModel model{omega_marker_rad_s, omega_imu_rad_s, time_s};
  RefineSettings o = options;
  o.estimate_offset = o.estimate_drift = false;
  o.huber_threshold = 0.0;  // the paper: plain least squares
  return gauss_newton(model, q_marker_imu_initial, gyro_bias_initial, ClockModel{}, o);
}

RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, const ClockModel& clock, GyroPrefix prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineSettings& options, const GyroIntegrationOptions& gyro_options) {
  return refine_increments(imu, orientation, windows, clock, &prefix, q_marker_imu_initial, gyro_bias_initial, options,
                           gyro_options);
}

RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, const ClockModel& clock, GyroPrefix* prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineSettings& options, const GyroIntegrationOptions& gyro_options) {
  const double margin = options.estimate_offset || options.estimate_drift ? 0.05 : 0.0;
  IncrementModel model(imu, orientation, windows, std::move(*prefix), clock, gyro_options, margin);
  const GiveBack give_back{prefix, model.prefix};
  std::size_t excluded = 0;
  if (options.whitening.valid()) {
    model.prepare(gyro_bias_initial, clock);
    const auto& at = options.whitening.measured_at;
    const bool same_start = at.known && at.gyro == imu.gyro_imu_rad_s.data() && at.windows == windows.size() &&
                            at.q_marker_imu.coeffs() == q_marker_imu_initial.coeffs() &&
                            at.gyro_bias_rad_s == gyro_bias_initial && at.offset_s == clock.offset_s &&
                            at.drift == clock.drift;
    excluded = same_start ? model.exclude(options.whitening.outliers)
                          : model.exclude_outliers(q_marker_imu_initial.toRotationMatrix(), gyro_bias_initial, clock,
                                                   options.whitening);
  }
  RefineResult out = gauss_newton(model, q_marker_imu_initial, gyro_bias_initial, clock, options);
  out.excluded = excluded;
  return out;
}

}  // namespace imualign
