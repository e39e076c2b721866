// The C++ anchor of `python -m benchmarks --cpp`: the gradient-projection step (4.8) with
// xi = dw/dq (5.2) on the Panda, written with Pinocchio (header-only) and fixed-size Eigen.
//
//   anchor MODEL_FILE Q_FILE
//
// MODEL_FILE (text): n, then per joint "type ax ay az R00..R22 tx ty tz" (type X, Y, Z for
// Pinocchio's RX/RY/RZ joints, U for a revolute joint about the unit axis a), the placement
// in the parent joint's frame; then q (n), v (6), k1, the number of timed calls, repeats.
// Q_FILE: N x n float64 (row-major) configurations for the batch.
//
// Prints one JSON object: the q_dot of both step paths and w, dw/dq of the first batch rows
// (checked against the Python side before any time is used), then the timings [s]: median over
// the repeats of the mean per call, measured with the thread's CPU clock.
//
// Two paths for dw/dq, both from one kinematics pass (computeJointJacobians):
//   hessian: computeJointKinematicHessians, then dw/dq_l = w sum_{r,i} X(r,i) H(r,i,l),
//            X = (J J^T)^-1 J by Eigen's LLT;
//   linear:  the O(n) contraction of the project (kinematics.kernels.contract_hessian),
//            which needs J alone.
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "pinocchio/multibody.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/kinematics-derivatives.hpp"

namespace pin = pinocchio;

#ifndef NJ
#define NJ 7
#endif
constexpr int N = NJ;
using Mat6N = Eigen::Matrix<double, 6, N>;
using VecN = Eigen::Matrix<double, N, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

static double thread_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

struct Arm {
  pin::Model model;
  pin::Data data;
  pin::JointIndex joint;
  pin::Data::Tensor3x H;
  pin::Data::Matrix6x Jd;
  Mat6N J;
  explicit Arm(pin::Model m)
      : model(std::move(m)), data(model), joint(model.njoints - 1), H(6, model.nv, model.nv),
        Jd(6, model.nv) {
    Jd.setZero();
  }

  // one kinematics pass; J (6, n) at the last joint's origin, world-aligned
  void kinematics(const VecN& q) {
    pin::computeJointJacobians(model, data, q);
    pin::getJointJacobian(model, data, joint, pin::LOCAL_WORLD_ALIGNED, Jd);
    J = Jd.leftCols<N>();
  }

  // w and dw/dq by the kinematic Hessian; X = G^-1 J
  double w_grad_hessian(const VecN& q, Mat6N& X, VecN& g) {
    kinematics(q);
    pin::computeJointKinematicHessians(model, data);
    H.setZero();
    pin::getJointKinematicHessian(model, data, joint, pin::LOCAL_WORLD_ALIGNED, H);
    const Mat6 G = J * J.transpose();
    Eigen::LLT<Mat6> llt(G);
    const auto& L = llt.matrixLLT();
    double w = 1.0;
    for (int a = 0; a < 6; ++a) w *= L(a, a);
    X = llt.solve(J);
    // dw/dq_l = w sum_{r,i} X(r,i) H(r,i,l); H is column-major (6, nv, nv)
    const double* h = H.data();
    const int nv = model.nv;
    for (int l = 0; l < N; ++l) {
      double s = 0.0;
      const double* hl = h + 6 * nv * l;
      for (int i = 0; i < N; ++i)
        for (int r = 0; r < 6; ++r) s += X(r, i) * hl[6 * i + r];
      g(l) = w * s;
    }
    return w;
  }

  // w and dw/dq by the O(n) contraction of J and Y = w G^-1 J (all joints revolute)
  double w_grad_linear(const VecN& q, Mat6N& X, VecN& g) {
    kinematics(q);
    const Mat6 G = J * J.transpose();
    Eigen::LLT<Mat6> llt(G);
    const auto& L = llt.matrixLLT();
    double w = 1.0;
    for (int a = 0; a < 6; ++a) w *= L(a, a);
    X = llt.solve(J);
    const Mat6N Y = w * X;
    double sx = 0, sy = 0, sz = 0;
    for (int i = N - 1; i >= 0; --i) {
      sx += (J(1, i) * Y(2, i) - J(2, i) * Y(1, i)) + (J(4, i) * Y(5, i) - J(5, i) * Y(4, i));
      sy += (J(2, i) * Y(0, i) - J(0, i) * Y(2, i)) + (J(5, i) * Y(3, i) - J(3, i) * Y(5, i));
      sz += (J(0, i) * Y(1, i) - J(1, i) * Y(0, i)) + (J(3, i) * Y(4, i) - J(4, i) * Y(3, i));
      g(i) = J(3, i) * sx + J(4, i) * sy + J(5, i) * sz;
    }
    double ex = 0, ey = 0, ez = 0;
    for (int l = 0; l < N; ++l) {
      g(l) += J(0, l) * ex + J(1, l) * ey + J(2, l) * ez;
      ex += Y(1, l) * J(5, l) - Y(2, l) * J(4, l);
      ey += Y(2, l) * J(3, l) - Y(0, l) * J(5, l);
      ez += Y(0, l) * J(4, l) - Y(1, l) * J(3, l);
    }
    return w;
  }

  // q_dot = J+ v + k1 (I - J+ J) xi = X^T (v - k1 J xi) + k1 xi
  template <bool Linear>
  void step(const VecN& q, const Vec6& v, double k1, VecN& qdot) {
    Mat6N X;
    VecN xi;
    if (Linear)
      w_grad_linear(q, X, xi);
    else
      w_grad_hessian(q, X, xi);
    const Vec6 s = v - k1 * (J * xi);
    qdot.noalias() = X.transpose() * s;
    qdot += k1 * xi;
  }
};

static pin::Model read_model(std::istream& in) {
  int n;
  in >> n;
  if (n != N) {
    std::cerr << "anchor: built for " << N << " joints, model has " << n << "\n";
    std::exit(2);
  }
  pin::Model model;
  pin::JointIndex parent = 0;
  for (int j = 0; j < n; ++j) {
    char type;
    Eigen::Vector3d axis, t;
    Eigen::Matrix3d R;
    in >> type >> axis[0] >> axis[1] >> axis[2];
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) in >> R(a, b);
    in >> t[0] >> t[1] >> t[2];
    const pin::SE3 place(R, t);
    const std::string name = "j" + std::to_string(j);
    if (type == 'X')
      parent = model.addJoint(parent, pin::JointModelRX(), place, name);
    else if (type == 'Y')
      parent = model.addJoint(parent, pin::JointModelRY(), place, name);
    else if (type == 'Z')
      parent = model.addJoint(parent, pin::JointModelRZ(), place, name);
    else
      parent = model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), place, name);
  }
  return model;
}

template <class F>
static double median_seconds(F&& f, long number, int repeat) {
  f();
  std::vector<double> t;
  for (int k = 0; k < repeat; ++k) {
    const double t0 = thread_seconds();
    for (long i = 0; i < number; ++i) f();
    t.push_back((thread_seconds() - t0) / double(number));
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

static void print_vec(const char* key, const double* x, long n, bool comma = true) {
  std::printf("\"%s\": [", key);
  for (long i = 0; i < n; ++i) std::printf("%s%.17g", i ? ", " : "", x[i]);
  std::printf("]%s\n", comma ? "," : "");
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: anchor MODEL_FILE Q_FILE\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  Arm arm(read_model(in));
  VecN q;
  Vec6 v;
  double k1;
  long number;
  int repeat;
  for (int i = 0; i < N; ++i) in >> q[i];
  for (int i = 0; i < 6; ++i) in >> v[i];
  in >> k1 >> number >> repeat;
  if (!in) {
    std::cerr << "anchor: could not read " << argv[1] << "\n";
    return 2;
  }
  std::ifstream qf(argv[2], std::ios::binary | std::ios::ate);
  const long bytes = long(qf.tellg());
  qf.seekg(0);
  const long rows = bytes / long(sizeof(double) * N);
  std::vector<double> Q(size_t(rows) * N);
  qf.read(reinterpret_cast<char*>(Q.data()), std::streamsize(rows * N * sizeof(double)));

  VecN qd_h, qd_l;
  arm.step<false>(q, v, k1, qd_h);
  arm.step<true>(q, v, k1, qd_l);
  // the batch's first rows, both paths
  const long check = std::min<long>(rows, 50);
  std::vector<double> wh(check), wl(check), gh(check * N), gl(check * N);
  for (long k = 0; k < check; ++k) {
    Eigen::Map<const VecN> qk(Q.data() + k * N);
    Mat6N X;
    VecN g;
    wh[k] = arm.w_grad_hessian(qk, X, g);
    std::copy(g.data(), g.data() + N, gh.data() + k * N);
    wl[k] = arm.w_grad_linear(qk, X, g);
    std::copy(g.data(), g.data() + N, gl.data() + k * N);
  }

  VecN out;
  const double t_h = median_seconds([&] { arm.step<false>(q, v, k1, out); }, number, repeat);
  const double t_l = median_seconds([&] { arm.step<true>(q, v, k1, out); }, number, repeat);
  std::vector<double> W(rows), Gr(size_t(rows) * N);
  auto batch = [&](bool linear) {
    Mat6N X;
    VecN g;
    for (long k = 0; k < rows; ++k) {
      Eigen::Map<const VecN> qk(Q.data() + k * N);
      W[k] = linear ? arm.w_grad_linear(qk, X, g) : arm.w_grad_hessian(qk, X, g);
      std::copy(g.data(), g.data() + N, Gr.data() + k * N);
    }
  };
  const double b_h = median_seconds([&] { batch(false); }, 1, 3);
  const double b_l = median_seconds([&] { batch(true); }, 1, 3);

  std::printf("{\n");
  print_vec("qdot_hessian", qd_h.data(), N);
  print_vec("qdot_linear", qd_l.data(), N);
  print_vec("batch_w_hessian", wh.data(), check);
  print_vec("batch_w_linear", wl.data(), check);
  print_vec("batch_grad_hessian", gh.data(), check * N);
  print_vec("batch_grad_linear", gl.data(), check * N);
  std::printf("\"step_hessian_s\": %.6e,\n\"step_linear_s\": %.6e,\n", t_h, t_l);
  std::printf("\"batch_hessian_s\": %.6e,\n\"batch_linear_s\": %.6e,\n", b_h, b_l);
  std::printf("\"batch_configs\": %ld,\n\"pinocchio\": \"%s\"\n}\n", rows, PINOCCHIO_VERSION);
  return 0;
}
