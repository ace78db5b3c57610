// Thin facade over Bullet for parsurg: a collision world (contacts between posed convex shapes) and a
// dynamics world (static, dynamic and kinematic rigid bodies). Plain data in and out; no Bullet type
// leaves bullet_bridge.cc. Objects are addressed by the dense u32 ids the add_* calls return.
#pragma once
#include <cstdint>
#include <memory>
#include "rust/cxx.h"

namespace parsurg {
namespace bullet {

struct Vec3;
struct Pose;
struct ShapeSpec;
struct CompoundChild;
struct ContactPair;
struct BodyState;

// Collision detection only: objects are posed from outside, contacts are read back.
class CollisionWorld {
 public:
  CollisionWorld();
  ~CollisionWorld();
  // `group` >= 0: objects of the same group never collide with one another (one arm's links).
  uint32_t add_object(const ShapeSpec &shape, const Pose &pose, int32_t group);
  void set_pose(uint32_t id, const Pose &pose);
  // Runs broad and narrow phase; one entry per manifold that holds contact points (deepest point).
  rust::Vec<ContactPair> detect();
  // Smallest signed distance between two objects, or `threshold_m` if they are at least that far apart.
  double distance(uint32_t a, uint32_t b, double threshold_m) const;
  uint32_t num_objects() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Rigid-body dynamics (one fixed step per call, no interpolation).
class DynamicsWorld {
 public:
  explicit DynamicsWorld(const Vec3 &gravity);
  ~DynamicsWorld();
  uint32_t add_static(const ShapeSpec &shape, const Pose &pose, double friction, double restitution);
  uint32_t add_static_compound(rust::Slice<const CompoundChild> children, const Pose &pose,
                               double friction, double restitution);
  uint32_t add_dynamic(const ShapeSpec &shape, const Pose &pose, double mass_kg, double friction,
                       double restitution);
  // A kinematic body is moved by set_pose and pushes dynamic ones; a dynamic one falls.
  void set_kinematic(uint32_t id, bool kinematic);
  void set_pose(uint32_t id, const Pose &pose);
  void step(double dt_secs);
  BodyState body_state(uint32_t id) const;
  uint32_t num_bodies() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::unique_ptr<CollisionWorld> new_collision_world();
std::unique_ptr<DynamicsWorld> new_dynamics_world(const Vec3 &gravity);

}  // namespace bullet
}  // namespace parsurg
