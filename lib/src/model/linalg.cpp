#include "wingman/linalg.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

// SLICOT SB02MD: continuous/discrete algebraic Riccati equation by the Schur vector method.
// Fortran calling convention (gfortran): every argument by reference, hidden string lengths last.
extern "C" void sb02md_(const char* dico, const char* hinv, const char* uplo, const char* scal,
                        const char* sort, const int* n, double* a, const int* lda, double* g,
                        const int* ldg, double* q, const int* ldq, double* rcond, double* wr,
                        double* wi, double* s, const int* lds, double* u, const int* ldu,
                        int* iwork, double* dwork, const int* ldwork, int* bwork, int* info,
                        std::size_t, std::size_t, std::size_t, std::size_t, std::size_t);

namespace wingman {

ZohModel DiscretiseZoh(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double dt_s) {
  const Eigen::Index n = a.rows(), m = b.cols();
  if (a.cols() != n || b.rows() != n) {
    throw std::invalid_argument("DiscretiseZoh: A must be square and B must have A's rows");
  }
  if (!(dt_s > 0.0)) throw std::invalid_argument("DiscretiseZoh: dt_s must be positive");
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(n + m, n + m);
  aug.topLeftCorner(n, n) = a * dt_s;
  aug.topRightCorner(n, m) = b * dt_s;
  const Eigen::MatrixXd e = aug.exp();
  return {e.topLeftCorner(n, n), e.topRightCorner(n, m)};
}

Eigen::MatrixXd SolveCare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                          const Eigen::MatrixXd& q, const Eigen::MatrixXd& r) {
  const int n = static_cast<int>(a.rows());
  if (a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != b.cols() ||
      r.cols() != b.cols()) {
    throw std::invalid_argument("SolveCare: inconsistent matrix sizes");
  }
  Eigen::LLT<Eigen::MatrixXd> r_llt(r);
  if (r_llt.info() != Eigen::Success) {
    throw std::runtime_error("SolveCare: R must be symmetric positive definite");
  }
  Eigen::MatrixXd a_w = a;
  Eigen::MatrixXd g = b * r_llt.solve(b.transpose());
  Eigen::MatrixXd x = 0.5 * (q + q.transpose());
  const int n2 = 2 * n, ldwork = std::max(2, 6 * n);
  double rcond = 0;
  std::vector<double> wr(n2), wi(n2), s(n2 * n2), u(n2 * n2), dwork(ldwork);
  std::vector<int> iwork(n2), bwork(n2);
  int info = 0;
  sb02md_("C", "D", "U", "G", "S", &n, a_w.data(), &n, g.data(), &n, x.data(), &n, &rcond,
          wr.data(), wi.data(), s.data(), &n2, u.data(), &n2, iwork.data(), dwork.data(), &ldwork,
          bwork.data(), &info, 1, 1, 1, 1, 1);
  if (info != 0) {
    static const char* kReasons[] = {
        "",
        "the Hamiltonian matrix is singular",
        "the QR algorithm failed to compute the Hamiltonian's eigenvalues",
        "the eigenvalues could not be reordered",
        "the Hamiltonian has fewer than n stable eigenvalues (not stabilisable/detectable)",
        "the stable invariant subspace is singular (no stabilising solution)"};
    const std::string why = info > 0 && info <= 5 ? kReasons[info] : "invalid argument";
    throw std::runtime_error("SolveCare: SB02MD info " + std::to_string(info) + ": " + why);
  }
  x = 0.5 * (x + x.transpose()).eval();
  const Eigen::MatrixXd k = r_llt.solve(b.transpose() * x);
  const Eigen::VectorXcd poles = (a - b * k).eigenvalues();
  for (Eigen::Index i = 0; i < poles.size(); ++i) {
    if (!(poles[i].real() < 0.0)) {
      throw std::runtime_error("SolveCare: solution does not stabilise A - BK");
    }
  }
  return x;
}

Eigen::MatrixXd Lqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r) {
  const Eigen::MatrixXd x = SolveCare(a, b, q, r);
  return r.llt().solve(b.transpose() * x);
}

}  // namespace wingman
