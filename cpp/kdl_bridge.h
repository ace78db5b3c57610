// Thin facade over orocos KDL for parsurg: a serial chain built from modified-DH rows, FK of every
// segment, the Jacobian and the position IK solvers. Plain data in and out; no KDL type leaves the .cc.
#pragma once
#include <memory>
#include "rust/cxx.h"

namespace parsurg {
namespace kdl {

struct DhJoint;
struct Pose;
struct IkOutcome;

class KdlChain {
 public:
  explicit KdlChain(rust::Slice<const DhJoint> joints, const Pose &tip_from_last);
  ~KdlChain();
  size_t num_joints() const;
  Pose fk(rust::Slice<const double> q) const;
  // DH frame of every joint (frame i after joint i moved), then the tool tip, all in the base frame.
  // Writes into `out` the DH frame of every joint (frame i after joint i moved), then the tool tip, all
  // in the base frame: one pass down the chain, no allocation.
  void link_frames_into(rust::Slice<const double> q, rust::Slice<Pose> out) const;
  rust::Vec<double> jacobian(rust::Slice<const double> q) const;
  IkOutcome ik_nr_jl(const Pose &goal, rust::Slice<const double> seed, uint32_t max_iterations,
                     double eps) const;
  IkOutcome ik_lma(const Pose &goal, rust::Slice<const double> seed, uint32_t max_iterations,
                   double eps) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::unique_ptr<KdlChain> new_kdl_chain(rust::Slice<const DhJoint> joints, const Pose &tip_from_last);

}  // namespace kdl
}  // namespace parsurg
