// Bullet facade: see bullet_bridge.h. Shapes are built from ShapeSpec with small collision margins
// (Bullet's default 4 cm margin is larger than a tissue piece); bad input throws std::invalid_argument,
// which cxx turns into a Rust Err.
#include "parsurg/cpp/bullet_bridge.h"

#include <btBulletCollisionCommon.h>
#include <btBulletDynamicsCommon.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpa2.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "parsurg/src/world/bullet_ffi.rs.h"

namespace parsurg {
namespace bullet {

namespace {

// Bullet's tolerances are absolute and tuned for bodies of 0.05–10 units (Bullet user manual, "Scaling
// the world"); a jaw is 10 mm. The facade therefore works in centimetres inside Bullet: every length
// (and linear velocity, gravity) crossing the bridge is scaled by this, angles and masses are not.
constexpr double kUnitsPerMetre = 100.0;

btScalar len(double metres) { return btScalar(metres * kUnitsPerMetre); }
double metres(btScalar units) { return double(units) / kUnitsPerMetre; }

// Largest collision margin used for boxes and cylinders (the margin is inside their dimensions).
constexpr double kMaxMarginM = 0.0005;
// Margin added around convex hulls (it grows the hull, so keep it small).
constexpr double kHullMarginM = 0.0001;

void check_finite(double v, const char *what) {
  if (!std::isfinite(v)) throw std::invalid_argument(std::string(what) + " is not finite");
}

btTransform to_bt(const Pose &p) {
  for (double v : p.p) check_finite(v, "pose position");
  double n2 = 0.0;
  for (double v : p.q) {
    check_finite(v, "pose rotation");
    n2 += v * v;
  }
  if (std::fabs(n2 - 1.0) > 1e-3) throw std::invalid_argument("pose rotation is not a unit quaternion");
  btQuaternion q(btScalar(p.q[0]), btScalar(p.q[1]), btScalar(p.q[2]), btScalar(p.q[3]));
  q.normalize();
  return btTransform(q, btVector3(len(p.p[0]), len(p.p[1]), len(p.p[2])));
}

// A length-like vector (position, linear velocity, gravity) back to metres.
Vec3 from_bt_len(const btVector3 &v) { return Vec3{metres(v.x()), metres(v.y()), metres(v.z())}; }
// A direction or angular velocity (no unit scale).
Vec3 from_bt_dir(const btVector3 &v) { return Vec3{double(v.x()), double(v.y()), double(v.z())}; }

Pose from_bt(const btTransform &t) {
  const btVector3 &o = t.getOrigin();
  const btQuaternion q = t.getRotation();
  Pose p;
  p.p = {metres(o.x()), metres(o.y()), metres(o.z())};
  p.q = {double(q.x()), double(q.y()), double(q.z()), double(q.w())};
  return p;
}

btVector3 to_bt(const Vec3 &v, double scale) {
  check_finite(v.x, "vector");
  check_finite(v.y, "vector");
  check_finite(v.z, "vector");
  return btVector3(btScalar(v.x * scale), btScalar(v.y * scale), btScalar(v.z * scale));
}
btVector3 to_bt_len(const Vec3 &v) { return to_bt(v, kUnitsPerMetre); }
btVector3 to_bt_dir(const Vec3 &v) { return to_bt(v, 1.0); }

void check_positive(double v, const char *what) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    throw std::invalid_argument(std::string(what) + " must be positive and finite, got " +
                                std::to_string(v));
  }
}

std::unique_ptr<btCollisionShape> make_shape(const ShapeSpec &s) {
  switch (s.kind) {
    case ShapeKind::Box: {
      for (double v : s.dims) check_positive(v, "box half extent");
      auto shape =
          std::make_unique<btBoxShape>(btVector3(len(s.dims[0]), len(s.dims[1]), len(s.dims[2])));
      const double smallest = std::min(s.dims[0], std::min(s.dims[1], s.dims[2]));
      shape->setMargin(len(std::min(kMaxMarginM, 0.25 * smallest)));
      return shape;
    }
    case ShapeKind::Cylinder: {
      check_positive(s.dims[0], "cylinder radius");
      check_positive(s.dims[1], "cylinder half height");
      auto shape = std::make_unique<btCylinderShapeZ>(
          btVector3(len(s.dims[0]), len(s.dims[0]), len(s.dims[1])));
      shape->setMargin(len(std::min(kMaxMarginM, 0.25 * std::min(s.dims[0], s.dims[1]))));
      return shape;
    }
    case ShapeKind::Capsule: {
      check_positive(s.dims[0], "capsule radius");
      if (!(s.dims[1] >= 0.0) || !std::isfinite(s.dims[1])) {
        throw std::invalid_argument("capsule half height must be >= 0 and finite");
      }
      return std::make_unique<btCapsuleShapeZ>(len(s.dims[0]), len(2.0 * s.dims[1]));
    }
    case ShapeKind::Sphere: {
      check_positive(s.dims[0], "sphere radius");
      return std::make_unique<btSphereShape>(len(s.dims[0]));
    }
    case ShapeKind::ConvexHull: {
      if (s.points.size() < 12 || s.points.size() % 3 != 0) {
        throw std::invalid_argument("convex hull needs at least 4 points given as xyz triples, got " +
                                    std::to_string(s.points.size()) + " values");
      }
      auto shape = std::make_unique<btConvexHullShape>();
      for (size_t i = 0; i < s.points.size(); i += 3) {
        check_finite(s.points[i], "hull point");
        check_finite(s.points[i + 1], "hull point");
        check_finite(s.points[i + 2], "hull point");
        shape->addPoint(btVector3(len(s.points[i]), len(s.points[i + 1]), len(s.points[i + 2])),
                        false);
      }
      shape->recalcLocalAabb();
      shape->setMargin(len(kHullMarginM));
      return shape;
    }
  }
  throw std::invalid_argument("unknown shape kind");
}

ContactPair deepest(const btPersistentManifold *m) {
  int ia = m->getBody0()->getUserIndex2();
  int ib = m->getBody1()->getUserIndex2();
  const bool swap = ia > ib;
  int best = 0;
  for (int j = 1; j < m->getNumContacts(); ++j) {
    if (m->getContactPoint(j).getDistance() < m->getContactPoint(best).getDistance()) best = j;
  }
  const btManifoldPoint &pt = m->getContactPoint(best);
  ContactPair c;
  c.a = uint32_t(swap ? ib : ia);
  c.b = uint32_t(swap ? ia : ib);
  c.point_on_a = from_bt_len(swap ? pt.getPositionWorldOnB() : pt.getPositionWorldOnA());
  c.point_on_b = from_bt_len(swap ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB());
  const btVector3 n = swap ? -pt.m_normalWorldOnB : pt.m_normalWorldOnB;
  c.normal_on_b = from_bt_dir(n);
  c.distance_m = metres(pt.getDistance());
  c.num_points = uint32_t(m->getNumContacts());
  return c;
}

// Objects of the same non-negative group (user index) are never paired.
struct GroupFilter : public btOverlapFilterCallback {
  bool needBroadphaseCollision(btBroadphaseProxy *p0, btBroadphaseProxy *p1) const override {
    const auto *a = static_cast<const btCollisionObject *>(p0->m_clientObject);
    const auto *b = static_cast<const btCollisionObject *>(p1->m_clientObject);
    const int ga = a->getUserIndex();
    const int gb = b->getUserIndex();
    return ga < 0 || gb < 0 || ga != gb;
  }
};

}  // namespace

struct CollisionWorld::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btCollisionWorld world{&dispatcher, &broadphase, &config};
  GroupFilter filter;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btCollisionObject>> objects;

  Impl() {
    // One absolute contact breaking threshold (Bullet's 0.02 units = 0.2 mm) for every pair, instead of
    // one relative to each shape's size (4 mm for a shaft, 0.1 mm for a jaw).
    dispatcher.setDispatcherFlags(dispatcher.getDispatcherFlags() &
                                  ~btCollisionDispatcher::CD_USE_RELATIVE_CONTACT_BREAKING_THRESHOLD);
    world.getPairCache()->setOverlapFilterCallback(&filter);
  }
  ~Impl() {
    for (auto &o : objects) world.removeCollisionObject(o.get());
  }
  btCollisionObject *get(uint32_t id) const {
    if (id >= objects.size()) throw std::invalid_argument("no collision object " + std::to_string(id));
    return objects[id].get();
  }
};

CollisionWorld::CollisionWorld() : impl_(std::make_unique<Impl>()) {}
CollisionWorld::~CollisionWorld() = default;

uint32_t CollisionWorld::add_object(const ShapeSpec &shape, const Pose &pose, int32_t group) {
  auto s = make_shape(shape);
  auto o = std::make_unique<btCollisionObject>();
  o->setCollisionShape(s.get());
  o->setWorldTransform(to_bt(pose));
  o->setUserIndex(group);
  const uint32_t id = uint32_t(impl_->objects.size());
  o->setUserIndex2(int(id));
  impl_->world.addCollisionObject(o.get());
  impl_->shapes.push_back(std::move(s));
  impl_->objects.push_back(std::move(o));
  return id;
}

void CollisionWorld::set_pose(uint32_t id, const Pose &pose) {
  impl_->get(id)->setWorldTransform(to_bt(pose));
}

rust::Vec<ContactPair> CollisionWorld::detect() {
  impl_->world.performDiscreteCollisionDetection();
  rust::Vec<ContactPair> out;
  const int n = impl_->dispatcher.getNumManifolds();
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold *m = impl_->dispatcher.getManifoldByIndexInternal(i);
    // Bullet keeps an empty manifold for every broad-phase pair: only those with points count.
    if (m->getNumContacts() > 0) out.push_back(deepest(m));
  }
  return out;
}

double CollisionWorld::distance(uint32_t a, uint32_t b, double threshold_m) const {
  check_positive(threshold_m, "distance threshold");
  const btCollisionObject *oa = impl_->get(a);
  const btCollisionObject *ob = impl_->get(b);
  const auto *sa = dynamic_cast<const btConvexShape *>(oa->getCollisionShape());
  const auto *sb = dynamic_cast<const btConvexShape *>(ob->getCollisionShape());
  if (sa == nullptr || sb == nullptr) throw std::invalid_argument("distance needs two convex shapes");
  // GJK on the shapes' cores (EPA when those overlap), then the margins: exact for convex pairs.
  // (btGjkPairDetector misjudges parallel box faces by millimetres; btGjkEpaSolver2 does not.)
  const btTransform &ta = oa->getWorldTransform();
  const btTransform &tb = ob->getWorldTransform();
  btVector3 guess = tb.getOrigin() - ta.getOrigin();
  if (guess.fuzzyZero()) guess = btVector3(1, 0, 0);
  btGjkEpaSolver2::sResults res;
  if (!btGjkEpaSolver2::SignedDistance(sa, ta, sb, tb, guess, res)) {
    throw std::runtime_error("GJK/EPA failed on objects " + std::to_string(a) + " and " +
                             std::to_string(b));
  }
  const double d = metres(res.distance - sa->getMargin() - sb->getMargin());
  return std::min(threshold_m, d);
}

uint32_t CollisionWorld::num_objects() const { return uint32_t(impl_->objects.size()); }

std::unique_ptr<CollisionWorld> new_collision_world() { return std::make_unique<CollisionWorld>(); }

struct DynamicsWorld::Impl {
  struct Body {
    std::unique_ptr<btDefaultMotionState> motion;
    std::unique_ptr<btRigidBody> body;
    double mass_kg;
    btVector3 inertia;
    bool dynamic;
  };
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<Body> bodies;

  ~Impl() {
    for (auto &b : bodies) world.removeRigidBody(b.body.get());
  }
  Body &get(uint32_t id) {
    if (id >= bodies.size()) throw std::invalid_argument("no rigid body " + std::to_string(id));
    return bodies[id];
  }
  const Body &get(uint32_t id) const {
    if (id >= bodies.size()) throw std::invalid_argument("no rigid body " + std::to_string(id));
    return bodies[id];
  }
  uint32_t add(btCollisionShape *shape, const Pose &pose, double mass, double friction,
               double restitution) {
    check_finite(friction, "friction");
    check_finite(restitution, "restitution");
    btVector3 inertia(0, 0, 0);
    if (mass > 0.0) shape->calculateLocalInertia(btScalar(mass), inertia);
    auto motion = std::make_unique<btDefaultMotionState>(to_bt(pose));
    btRigidBody::btRigidBodyConstructionInfo info(btScalar(mass), motion.get(), shape, inertia);
    info.m_friction = btScalar(friction);
    info.m_restitution = btScalar(restitution);
    auto body = std::make_unique<btRigidBody>(info);
    // Sleep only when truly still, 2 mm/s and 0.02 rad/s (Bullet's defaults, 0.8 units/s and 1 rad/s,
    // suit metre-sized bodies).
    body->setSleepingThresholds(len(0.002), btScalar(0.02));
    const uint32_t id = uint32_t(bodies.size());
    body->setUserIndex2(int(id));
    world.addRigidBody(body.get());
    bodies.push_back(Body{std::move(motion), std::move(body), mass, inertia, mass > 0.0});
    return id;
  }
};

DynamicsWorld::DynamicsWorld(const Vec3 &gravity) : impl_(std::make_unique<Impl>()) {
  impl_->world.setGravity(to_bt_len(gravity));
}
DynamicsWorld::~DynamicsWorld() = default;

uint32_t DynamicsWorld::add_static(const ShapeSpec &shape, const Pose &pose, double friction,
                                   double restitution) {
  impl_->shapes.push_back(make_shape(shape));
  return impl_->add(impl_->shapes.back().get(), pose, 0.0, friction, restitution);
}

uint32_t DynamicsWorld::add_static_compound(rust::Slice<const CompoundChild> children,
                                            const Pose &pose, double friction, double restitution) {
  if (children.empty()) throw std::invalid_argument("a compound needs at least one child");
  auto compound = std::make_unique<btCompoundShape>();
  for (const auto &c : children) {
    impl_->shapes.push_back(make_shape(c.shape));
    compound->addChildShape(to_bt(c.local), impl_->shapes.back().get());
  }
  impl_->shapes.push_back(std::move(compound));
  return impl_->add(impl_->shapes.back().get(), pose, 0.0, friction, restitution);
}

uint32_t DynamicsWorld::add_dynamic(const ShapeSpec &shape, const Pose &pose, double mass_kg,
                                    double friction, double restitution) {
  check_positive(mass_kg, "mass");
  impl_->shapes.push_back(make_shape(shape));
  return impl_->add(impl_->shapes.back().get(), pose, mass_kg, friction, restitution);
}

void DynamicsWorld::set_kinematic(uint32_t id, bool kinematic) {
  auto &b = impl_->get(id);
  if (b.mass_kg <= 0.0) throw std::invalid_argument("body " + std::to_string(id) + " is static");
  if (kinematic == !b.dynamic) return;
  btRigidBody *body = b.body.get();
  impl_->world.removeRigidBody(body);
  if (kinematic) {
    body->setMassProps(0, btVector3(0, 0, 0));
    body->setCollisionFlags(body->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
    body->setActivationState(DISABLE_DEACTIVATION);
  } else {
    body->setMassProps(btScalar(b.mass_kg), b.inertia);
    body->setCollisionFlags(body->getCollisionFlags() & ~btCollisionObject::CF_KINEMATIC_OBJECT);
    body->forceActivationState(ACTIVE_TAG);
    body->setDeactivationTime(0);
  }
  body->setLinearVelocity(btVector3(0, 0, 0));
  body->setAngularVelocity(btVector3(0, 0, 0));
  body->updateInertiaTensor();
  impl_->world.addRigidBody(body);
  b.dynamic = !kinematic;
}

void DynamicsWorld::set_pose(uint32_t id, const Pose &pose) {
  auto &b = impl_->get(id);
  const btTransform t = to_bt(pose);
  b.motion->setWorldTransform(t);
  b.body->setWorldTransform(t);
  if (b.dynamic) b.body->activate(true);
}

void DynamicsWorld::step(double dt_secs) {
  check_positive(dt_secs, "time step");
  // maxSubSteps = 0: exactly one step of dt_secs, no interpolation of motion states.
  impl_->world.stepSimulation(btScalar(dt_secs), 0);
}

BodyState DynamicsWorld::body_state(uint32_t id) const {
  const auto &b = impl_->get(id);
  BodyState s;
  s.pose = from_bt(b.body->getWorldTransform());
  s.linear_velocity = from_bt_len(b.body->getLinearVelocity());
  s.angular_velocity = from_bt_dir(b.body->getAngularVelocity());
  return s;
}

uint32_t DynamicsWorld::num_bodies() const { return uint32_t(impl_->bodies.size()); }

std::unique_ptr<DynamicsWorld> new_dynamics_world(const Vec3 &gravity) {
  return std::make_unique<DynamicsWorld>(gravity);
}

}  // namespace bullet
}  // namespace parsurg
