// The C++ anchor of the tree benchmark (`python -m benchmarks --cpp`, benchmarks/trees.py):
// every frame's pose and LOCAL_WORLD_ALIGNED Jacobian of a kinematic tree (TIAGo dual), with
// Pinocchio (header-only, dynamic-size Eigen).
//
//   tree_anchor MODEL_FILE
//
// MODEL_FILE (text): nj nf; per joint "parent type ax ay az R00..R22 tx ty tz" (parent the
// Pinocchio joint id, 0 for the universe; type X, Y, Z for RX/RY/RZ, U for a revolute joint
// about the unit axis a, P for a prismatic one along it) with its placement in the parent
// joint's frame; per frame "parent R00..R22 tx ty tz"; then q (nj), the number of timed calls
// and the repeats.
//
// One call: computeJointJacobians (forward kinematics and the joint Jacobians), then
// updateFramePlacements, then getFrameJacobian(LOCAL_WORLD_ALIGNED) of every frame into its
// own zeroed 6 x nv block. Prints one JSON object: the frames' poses and Jacobians at q (checked
// against the Python side) and the median over the repeats of the mean time per call [s],
// measured with the thread's CPU clock.
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pinocchio/multibody.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/jacobian.hpp"

namespace pin = pinocchio;

static double thread_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

static pin::SE3 read_se3(std::istream& in) {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) in >> R(r, c);
  in >> t(0) >> t(1) >> t(2);
  return pin::SE3(R, t);
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: tree_anchor MODEL_FILE\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  int nj = 0, nf = 0;
  in >> nj >> nf;
  pin::Model model;
  for (int j = 0; j < nj; ++j) {
    int parent;
    std::string type;
    Eigen::Vector3d a;
    in >> parent >> type >> a(0) >> a(1) >> a(2);
    const pin::SE3 M = read_se3(in);
    const std::string name = "j" + std::to_string(j);
    if (type == "X")
      model.addJoint(parent, pin::JointModelRX(), M, name);
    else if (type == "Y")
      model.addJoint(parent, pin::JointModelRY(), M, name);
    else if (type == "Z")
      model.addJoint(parent, pin::JointModelRZ(), M, name);
    else if (type == "U")
      model.addJoint(parent, pin::JointModelRevoluteUnaligned(a), M, name);
    else
      model.addJoint(parent, pin::JointModelPrismaticUnaligned(a), M, name);
  }
  std::vector<pin::FrameIndex> fids;
  for (int f = 0; f < nf; ++f) {
    int parent;
    in >> parent;
    const pin::SE3 M = read_se3(in);
    fids.push_back(model.addFrame(
        pin::Frame("f" + std::to_string(f), parent, M, pin::OP_FRAME)));
  }
  Eigen::VectorXd q(model.nq);
  for (int i = 0; i < model.nq; ++i) in >> q(i);
  long number = 0;
  int repeat = 0;
  in >> number >> repeat;
  pin::Data data(model);
  std::vector<pin::Data::Matrix6x> J(nf, pin::Data::Matrix6x::Zero(6, model.nv));

  auto call = [&]() {
    pin::computeJointJacobians(model, data, q);
    pin::updateFramePlacements(model, data);
    for (int f = 0; f < nf; ++f) {
      J[f].setZero();
      pin::getFrameJacobian(model, data, fids[f], pin::LOCAL_WORLD_ALIGNED, J[f]);
    }
  };
  call();
  std::printf("{\"poses\": [");
  for (int f = 0; f < nf; ++f) {
    const auto H = data.oMf[fids[f]].toHomogeneousMatrix();
    std::printf("%s[", f ? ", " : "");
    for (int k = 0; k < 16; ++k) std::printf("%s%.17g", k ? ", " : "", H(k / 4, k % 4));
    std::printf("]");
  }
  std::printf("], \"J\": [");
  for (int f = 0; f < nf; ++f) {
    std::printf("%s[", f ? ", " : "");
    for (int k = 0; k < 6 * model.nv; ++k)
      std::printf("%s%.17g", k ? ", " : "", J[f](k / model.nv, k % model.nv));
    std::printf("]");
  }
  std::vector<double> times;
  for (int r = 0; r < repeat; ++r) {
    const double t0 = thread_seconds();
    for (long k = 0; k < number; ++k) call();
    times.push_back((thread_seconds() - t0) / double(number));
  }
  std::sort(times.begin(), times.end());
  std::printf("], \"frames_s\": %.9g, \"nv\": %d}\n", times[times.size() / 2], int(model.nv));
  return 0;
}
