//! Safe Rust face of the Bullet bridge: a collision world and a dynamics world addressed by ids,
//! speaking nalgebra. The only user of `bullet_ffi`; no cxx or Bullet type leaves this file.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::bullet_ffi::ffi;

/// Bullet refused a request (bad shape, bad id, non-finite pose).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("Bullet refused {what}: {message}")]
pub struct BulletError {
    pub what: &'static str,
    pub message: String,
}

fn refused(what: &'static str) -> impl FnOnce(cxx::Exception) -> BulletError {
    move |e| BulletError {
        what,
        message: e.what().to_owned(),
    }
}

/// A convex shape in its own frame (metres); axes of symmetry along z.
#[derive(Debug, Clone, PartialEq)]
pub enum ConvexShape {
    Box {
        half_extents_m: Vector3<f64>,
    },
    Cylinder {
        radius_m: f64,
        half_height_m: f64,
    },
    /// A cylinder of `half_height_m` with hemispherical caps of `radius_m` beyond it.
    Capsule {
        radius_m: f64,
        half_height_m: f64,
    },
    Sphere {
        radius_m: f64,
    },
    ConvexHull {
        points_m: Vec<Point3<f64>>,
    },
}

impl ConvexShape {
    fn spec(&self) -> ffi::ShapeSpec {
        let (kind, dims, points) = match self {
            Self::Box { half_extents_m: h } => (ffi::ShapeKind::Box, [h.x, h.y, h.z], Vec::new()),
            Self::Cylinder {
                radius_m,
                half_height_m,
            } => (
                ffi::ShapeKind::Cylinder,
                [*radius_m, *half_height_m, 0.0],
                Vec::new(),
            ),
            Self::Capsule {
                radius_m,
                half_height_m,
            } => (
                ffi::ShapeKind::Capsule,
                [*radius_m, *half_height_m, 0.0],
                Vec::new(),
            ),
            Self::Sphere { radius_m } => {
                (ffi::ShapeKind::Sphere, [*radius_m, 0.0, 0.0], Vec::new())
            }
            Self::ConvexHull { points_m } => (
                ffi::ShapeKind::ConvexHull,
                [0.0; 3],
                points_m.iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
            ),
        };
        ffi::ShapeSpec { kind, dims, points }
    }
}

/// An object of a [`CollisionWorld`] or a body of a [`DynamicsWorld`] (ids are dense, from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct BodyId(pub u32);

/// The deepest point of one contact manifold between `a` and `b` (`a < b`), world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub a: BodyId,
    pub b: BodyId,
    pub point_on_a: Point3<f64>,
    pub point_on_b: Point3<f64>,
    pub normal_on_b: Vector3<f64>,
    /// Signed distance; negative when the shapes interpenetrate.
    pub distance_m: f64,
    pub num_points: u32,
}

/// A rigid body's pose and velocities, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub world_from_body: Isometry3<f64>,
    pub linear_velocity_m_s: Vector3<f64>,
    pub angular_velocity_rad_s: Vector3<f64>,
}

fn pose(iso: &Isometry3<f64>) -> ffi::Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.coords;
    ffi::Pose {
        p: [t.x, t.y, t.z],
        q: [q.x, q.y, q.z, q.w],
    }
}

fn from_pose(p: &ffi::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.p[0], p.p[1], p.p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p.q[3], p.q[0], p.q[1], p.q[2])),
    )
}

fn vec3(v: &Vector3<f64>) -> ffi::Vec3 {
    ffi::Vec3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn from_vec3(v: &ffi::Vec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn contact(c: &ffi::ContactPair) -> Contact {
    Contact {
        a: BodyId(c.a),
        b: BodyId(c.b),
        point_on_a: from_vec3(&c.point_on_a).into(),
        point_on_b: from_vec3(&c.point_on_b).into(),
        normal_on_b: from_vec3(&c.normal_on_b),
        distance_m: c.distance_m,
        num_points: c.num_points,
    }
}

/// Contacts sorted by (a, b), so that callers never depend on Bullet's pair-cache order.
fn sorted(raw: Vec<ffi::ContactPair>) -> Vec<Contact> {
    let mut out: Vec<Contact> = raw.iter().map(contact).collect();
    out.sort_by_key(|c| (c.a, c.b));
    out
}

/// Collision detection between posed shapes (the instruments).
pub struct CollisionWorld {
    inner: cxx::UniquePtr<ffi::CollisionWorld>,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("objects", &self.inner.num_objects())
            .finish()
    }
}

impl CollisionWorld {
    pub fn new() -> Result<Self, BulletError> {
        let inner = ffi::new_collision_world().map_err(refused("a collision world"))?;
        Ok(Self { inner })
    }

    /// Adds an object. Objects sharing a `group` (one arm's links) are never tested against each other;
    /// `None` collides with everything.
    pub fn add(
        &mut self,
        shape: &ConvexShape,
        world_from_object: &Isometry3<f64>,
        group: Option<u16>,
    ) -> Result<BodyId, BulletError> {
        let group = group.map_or(-1, i32::from);
        self.inner
            .pin_mut()
            .add_object(&shape.spec(), &pose(world_from_object), group)
            .map(BodyId)
            .map_err(refused("a collision object"))
    }

    pub fn set_pose(
        &mut self,
        id: BodyId,
        world_from_object: &Isometry3<f64>,
    ) -> Result<(), BulletError> {
        self.inner
            .pin_mut()
            .set_pose(id.0, &pose(world_from_object))
            .map_err(refused("a pose"))
    }

    /// Runs collision detection; one [`Contact`] per manifold that holds points (pairs closer than
    /// Bullet's 2 cm breaking threshold), sorted by ids. Penetration is `distance_m < 0`.
    pub fn detect(&mut self) -> Result<Vec<Contact>, BulletError> {
        self.inner
            .pin_mut()
            .detect()
            .map(sorted)
            .map_err(refused("collision detection"))
    }

    /// Smallest signed distance between `a` and `b`, or `threshold_m` when they are at least that far apart.
    pub fn distance(&self, a: BodyId, b: BodyId, threshold_m: f64) -> Result<f64, BulletError> {
        self.inner
            .distance(a.0, b.0, threshold_m)
            .map_err(refused("a distance query"))
    }
}

/// Rigid-body dynamics: static surfaces, falling pieces, kinematic (carried) pieces.
pub struct DynamicsWorld {
    inner: cxx::UniquePtr<ffi::DynamicsWorld>,
}

impl std::fmt::Debug for DynamicsWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DynamicsWorld")
            .field("bodies", &self.inner.num_bodies())
            .finish()
    }
}

/// Surface properties of a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub friction: f64,
    pub restitution: f64,
}

impl DynamicsWorld {
    pub fn new(gravity_m_s2: &Vector3<f64>) -> Result<Self, BulletError> {
        let inner =
            ffi::new_dynamics_world(&vec3(gravity_m_s2)).map_err(refused("a dynamics world"))?;
        Ok(Self { inner })
    }

    pub fn add_static(
        &mut self,
        shape: &ConvexShape,
        world_from_body: &Isometry3<f64>,
        material: Material,
    ) -> Result<BodyId, BulletError> {
        self.inner
            .pin_mut()
            .add_static(
                &shape.spec(),
                &pose(world_from_body),
                material.friction,
                material.restitution,
            )
            .map(BodyId)
            .map_err(refused("a static body"))
    }

    /// A static body made of convex parts, each posed in the body's frame (the bowl).
    pub fn add_static_compound(
        &mut self,
        parts: &[(ConvexShape, Isometry3<f64>)],
        world_from_body: &Isometry3<f64>,
        material: Material,
    ) -> Result<BodyId, BulletError> {
        let children: Vec<ffi::CompoundChild> = parts
            .iter()
            .map(|(s, local)| ffi::CompoundChild {
                shape: s.spec(),
                local: pose(local),
            })
            .collect();
        self.inner
            .pin_mut()
            .add_static_compound(
                &children,
                &pose(world_from_body),
                material.friction,
                material.restitution,
            )
            .map(BodyId)
            .map_err(refused("a static compound"))
    }

    pub fn add_dynamic(
        &mut self,
        shape: &ConvexShape,
        world_from_body: &Isometry3<f64>,
        mass_kg: f64,
        material: Material,
    ) -> Result<BodyId, BulletError> {
        self.inner
            .pin_mut()
            .add_dynamic(
                &shape.spec(),
                &pose(world_from_body),
                mass_kg,
                material.friction,
                material.restitution,
            )
            .map(BodyId)
            .map_err(refused("a dynamic body"))
    }

    /// Kinematic: moved only by [`Self::set_pose`]. Dynamic again: at rest, then falls.
    pub fn set_kinematic(&mut self, id: BodyId, kinematic: bool) -> Result<(), BulletError> {
        self.inner
            .pin_mut()
            .set_kinematic(id.0, kinematic)
            .map_err(refused("a kinematic switch"))
    }

    pub fn set_pose(
        &mut self,
        id: BodyId,
        world_from_body: &Isometry3<f64>,
    ) -> Result<(), BulletError> {
        self.inner
            .pin_mut()
            .set_pose(id.0, &pose(world_from_body))
            .map_err(refused("a pose"))
    }

    /// One fixed step of `dt_secs`.
    pub fn step(&mut self, dt_secs: f64) -> Result<(), BulletError> {
        self.inner
            .pin_mut()
            .step(dt_secs)
            .map_err(refused("a step"))
    }

    pub fn body_state(&self, id: BodyId) -> Result<BodyState, BulletError> {
        let s = self
            .inner
            .body_state(id.0)
            .map_err(refused("a body state"))?;
        Ok(BodyState {
            world_from_body: from_pose(&s.pose),
            linear_velocity_m_s: from_vec3(&s.linear_velocity),
            angular_velocity_rad_s: from_vec3(&s.angular_velocity),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    #[test]
    fn overlapping_boxes_report_penetration_and_far_ones_nothing() {
        let mut w = CollisionWorld::new().unwrap();
        let cube = ConvexShape::Box {
            half_extents_m: Vector3::repeat(0.005),
        };
        let a = w.add(&cube, &at(0.0, 0.0, 0.0), Some(0)).unwrap();
        let b = w.add(&cube, &at(0.009, 0.0, 0.0), Some(1)).unwrap();
        let c = w.add(&cube, &at(0.5, 0.0, 0.0), Some(2)).unwrap();
        let contacts = w.detect().unwrap();
        assert_eq!(contacts.len(), 1, "{contacts:?}");
        assert_eq!((contacts[0].a, contacts[0].b), (a, b));
        assert!(
            (contacts[0].distance_m + 0.001).abs() < 1e-4,
            "{contacts:?}"
        );
        assert_eq!(w.distance(a, c, 0.001).unwrap(), 0.001);
        w.set_pose(b, &at(0.0125, 0.0, 0.0)).unwrap();
        let d = w.distance(a, b, 0.01).unwrap();
        assert!((d - 0.0025).abs() < 1e-4, "distance {d}");
    }

    #[test]
    fn same_group_never_collides() {
        let mut w = CollisionWorld::new().unwrap();
        let s = ConvexShape::Sphere { radius_m: 0.004 };
        w.add(&s, &at(0.0, 0.0, 0.0), Some(3)).unwrap();
        w.add(&s, &at(0.001, 0.0, 0.0), Some(3)).unwrap();
        assert!(w.detect().unwrap().is_empty());
    }

    #[test]
    fn bad_input_is_an_error_not_an_abort() {
        let mut w = CollisionWorld::new().unwrap();
        let bad = ConvexShape::Box {
            half_extents_m: Vector3::new(0.01, -1.0, 0.01),
        };
        assert!(w.add(&bad, &at(0.0, 0.0, 0.0), None).is_err());
        assert!(w.set_pose(BodyId(7), &at(0.0, 0.0, 0.0)).is_err());
        let hull = ConvexShape::ConvexHull {
            points_m: vec![Point3::origin()],
        };
        assert!(w.add(&hull, &at(0.0, 0.0, 0.0), None).is_err());
    }

    #[test]
    fn a_small_box_falls_onto_a_slab_and_rests_on_it() {
        let mut w = DynamicsWorld::new(&Vector3::new(0.0, 0.0, -9.81)).unwrap();
        let m = Material {
            friction: 0.8,
            restitution: 0.0,
        };
        let slab = ConvexShape::Box {
            half_extents_m: Vector3::new(0.05, 0.05, 0.005),
        };
        w.add_static(&slab, &at(0.0, 0.0, -0.005), m).unwrap();
        let piece = ConvexShape::Box {
            half_extents_m: Vector3::new(0.003, 0.003, 0.002),
        };
        let id = w.add_dynamic(&piece, &at(0.0, 0.0, 0.03), 1e-4, m).unwrap();
        for _ in 0..1000 {
            w.step(0.001).unwrap();
        }
        let s = w.body_state(id).unwrap();
        let z = s.world_from_body.translation.vector.z;
        assert!((z - 0.002).abs() < 5e-4, "rests at z = {z}");
        assert!(s.linear_velocity_m_s.norm() < 0.005);
    }
}
