// KDL facade: see kdl_bridge.h. Modified DH (Craig) rows become KDL segments; the tool-tip offset is
// a final fixed segment. Exceptions (bad sizes) become Rust `Err` through cxx's Result.
#include "parsurg/cpp/kdl_bridge.h"

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "parsurg/src/kinematics/kdl_ffi.rs.h"

namespace parsurg {
namespace kdl {

namespace {

KDL::Frame to_kdl(const Pose &p) {
  const auto &m = p.m;
  return KDL::Frame(KDL::Rotation(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]),
                    KDL::Vector(m[3], m[7], m[11]));
}

Pose from_kdl(const KDL::Frame &f) {
  Pose p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.m[r * 4 + c] = f.M(r, c);
    p.m[r * 4 + 3] = f.p(r);
  }
  p.m[12] = 0.0;
  p.m[13] = 0.0;
  p.m[14] = 0.0;
  p.m[15] = 1.0;
  return p;
}

// The fixed part of modified-DH row i: RotX(alpha) * TransX(a).
KDL::Frame dh_prefix(const DhJoint &j) {
  return KDL::Frame(KDL::Rotation::RotX(j.alpha)) * KDL::Frame(KDL::Vector(j.a, 0.0, 0.0));
}

// The fixed part of row i that commutes with its own joint motion: RotZ(theta) * TransZ(d), with the
// dVRK's offset folded into theta (revolute) or d (prismatic). The KDL joint itself moves by q alone.
KDL::Frame dh_suffix(const DhJoint &j) {
  const double theta = j.prismatic ? j.theta : j.theta + j.offset;
  const double d = j.prismatic ? j.d + j.offset : j.d;
  return KDL::Frame(KDL::Rotation::RotZ(theta), KDL::Vector(0.0, 0.0, d));
}

}  // namespace

struct KdlChain::Impl {
  KDL::Chain chain;
  KDL::JntArray qmin, qmax;
  std::unique_ptr<KDL::ChainFkSolverPos_recursive> fk;
  std::unique_ptr<KDL::ChainIkSolverVel_pinv> ik_vel;
  std::unique_ptr<KDL::ChainJntToJacSolver> jac;
  // Position-IK solvers, built on first use for the (max_iterations, eps) asked for and reused:
  // constructing them allocates, and the sim calls IK every control period of a move_cp.
  std::unique_ptr<KDL::ChainIkSolverPos_NR_JL> nr_jl;
  std::unique_ptr<KDL::ChainIkSolverPos_LMA> lma;
  uint32_t nr_jl_iterations = 0, lma_iterations = 0;
  double nr_jl_eps = 0.0, lma_eps = 0.0;
  // 1-based segment counts after which the chain sits on DH frame 1..n, then the tool tip.
  std::vector<int> dh_frame_segments;

  KDL::JntArray to_array(rust::Slice<const double> q) const {
    if (q.size() != chain.getNrOfJoints()) {
      throw std::invalid_argument("expected " + std::to_string(chain.getNrOfJoints()) +
                                  " joint values, got " + std::to_string(q.size()));
    }
    KDL::JntArray a(chain.getNrOfJoints());
    for (size_t i = 0; i < q.size(); ++i) a(i) = q[i];
    return a;
  }

  IkOutcome outcome(int status, const KDL::JntArray &q) const {
    IkOutcome out;
    out.status = status;
    for (unsigned i = 0; i < q.rows(); ++i) out.q.push_back(q(i));
    return out;
  }
};

KdlChain::KdlChain(rust::Slice<const DhJoint> joints, const Pose &tip_from_last)
    : impl_(new Impl) {
  if (joints.empty()) throw std::invalid_argument("a chain needs at least one joint");
  auto &chain = impl_->chain;
  // Segment 0: no joint, frame = prefix of row 1. Segment i: joint i, then suffix of row i and prefix
  // of row i+1. The last segment ends with the suffix of the last row; the tool tip follows as a fixed
  // segment.
  chain.addSegment(KDL::Segment("base", KDL::Joint(KDL::Joint::Fixed), dh_prefix(joints[0])));
  const size_t n = joints.size();
  impl_->qmin.resize(n);
  impl_->qmax.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const DhJoint &j = joints[i];
    KDL::Joint joint = KDL::Joint(j.prismatic ? KDL::Joint::TransZ : KDL::Joint::RotZ);
    chain.addSegment(KDL::Segment("link" + std::to_string(i + 1), joint, dh_suffix(j)));
    impl_->dh_frame_segments.push_back(static_cast<int>(chain.getNrOfSegments()));
    if (i + 1 < n) {
      chain.addSegment(KDL::Segment("prefix" + std::to_string(i + 2),
                                    KDL::Joint(KDL::Joint::Fixed), dh_prefix(joints[i + 1])));
    }
    impl_->qmin(i) = j.qmin;
    impl_->qmax(i) = j.qmax;
  }
  chain.addSegment(KDL::Segment("tool_tip", KDL::Joint(KDL::Joint::Fixed), to_kdl(tip_from_last)));
  impl_->dh_frame_segments.push_back(static_cast<int>(chain.getNrOfSegments()));
  impl_->fk.reset(new KDL::ChainFkSolverPos_recursive(chain));
  impl_->ik_vel.reset(new KDL::ChainIkSolverVel_pinv(chain));
  impl_->jac.reset(new KDL::ChainJntToJacSolver(chain));
}

KdlChain::~KdlChain() = default;

size_t KdlChain::num_joints() const { return impl_->chain.getNrOfJoints(); }

Pose KdlChain::fk(rust::Slice<const double> q) const {
  KDL::JntArray a = impl_->to_array(q);
  KDL::Frame f;
  if (impl_->fk->JntToCart(a, f) < 0) throw std::runtime_error("KDL forward kinematics failed");
  return from_kdl(f);
}

void KdlChain::link_frames_into(rust::Slice<const double> q, rust::Slice<Pose> out) const {
  const Impl &m = *impl_;
  if (q.size() != m.chain.getNrOfJoints()) {
    throw std::invalid_argument("expected " + std::to_string(m.chain.getNrOfJoints()) +
                                " joint values, got " + std::to_string(q.size()));
  }
  if (out.size() != m.dh_frame_segments.size()) {
    throw std::invalid_argument("expected room for " + std::to_string(m.dh_frame_segments.size()) +
                                " link frames, got " + std::to_string(out.size()));
  }
  // The products ChainFkSolverPos_recursive::JntToCart(q, f, s) forms for each s, in its order
  // (identity, then f = f * segment(i).pose(q_j) left to right), shared between the frames instead of
  // redone from the base for each: the same floating-point operations, so the same bits.
  KDL::Frame f = KDL::Frame::Identity();
  size_t joint = 0, next = 0;
  const unsigned segments = m.chain.getNrOfSegments();
  for (unsigned i = 0; i < segments && next < out.size(); ++i) {
    const KDL::Segment &segment = m.chain.getSegment(i);
    if (segment.getJoint().getType() != KDL::Joint::Fixed) {
      f = f * segment.pose(q[joint]);
      ++joint;
    } else {
      f = f * segment.pose(0.0);
    }
    if (static_cast<int>(i) + 1 == m.dh_frame_segments[next]) out[next++] = from_kdl(f);
  }
}

rust::Vec<double> KdlChain::jacobian(rust::Slice<const double> q) const {
  KDL::JntArray a = impl_->to_array(q);
  KDL::Jacobian j(a.rows());
  if (impl_->jac->JntToJac(a, j) < 0) throw std::runtime_error("KDL Jacobian failed");
  rust::Vec<double> out;
  for (unsigned r = 0; r < 6; ++r)
    for (unsigned c = 0; c < j.columns(); ++c) out.push_back(j(r, c));
  return out;
}

IkOutcome KdlChain::ik_nr_jl(const Pose &goal, rust::Slice<const double> seed,
                             uint32_t max_iterations, double eps) const {
  KDL::JntArray init = impl_->to_array(seed);
  KDL::JntArray q(init.rows());
  Impl &m = *impl_;
  if (!m.nr_jl || m.nr_jl_iterations != max_iterations || m.nr_jl_eps != eps) {
    m.nr_jl.reset(new KDL::ChainIkSolverPos_NR_JL(m.chain, m.qmin, m.qmax, *m.fk, *m.ik_vel,
                                                  max_iterations, eps));
    m.nr_jl_iterations = max_iterations;
    m.nr_jl_eps = eps;
  }
  int status = m.nr_jl->CartToJnt(init, to_kdl(goal), q);
  return impl_->outcome(status, q);
}

IkOutcome KdlChain::ik_lma(const Pose &goal, rust::Slice<const double> seed,
                           uint32_t max_iterations, double eps) const {
  KDL::JntArray init = impl_->to_array(seed);
  KDL::JntArray q(init.rows());
  Impl &m = *impl_;
  if (!m.lma || m.lma_iterations != max_iterations || m.lma_eps != eps) {
    m.lma.reset(new KDL::ChainIkSolverPos_LMA(m.chain, eps, static_cast<int>(max_iterations)));
    m.lma_iterations = max_iterations;
    m.lma_eps = eps;
  }
  int status = m.lma->CartToJnt(init, to_kdl(goal), q);
  return impl_->outcome(status, q);
}

std::unique_ptr<KdlChain> new_kdl_chain(rust::Slice<const DhJoint> joints,
                                        const Pose &tip_from_last) {
  return std::unique_ptr<KdlChain>(new KdlChain(joints, tip_from_last));
}

}  // namespace kdl
}  // namespace parsurg
