//! The cxx bridge to `cpp/bullet_bridge.{h,cc}`: plain data across, nothing else.
//! Only `world::bullet` uses it; no Bullet or cxx type leaves that module.

#[cxx::bridge(namespace = "parsurg::bullet")]
pub(crate) mod ffi {
    /// A 3-vector (m, m/s or rad/s).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Vec3 {
        x: f64,
        y: f64,
        z: f64,
    }

    /// A rigid pose: translation (m) and unit quaternion `[x, y, z, w]`.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Pose {
        p: [f64; 3],
        q: [f64; 4],
    }

    /// Which primitive a [`ShapeSpec`] describes.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum ShapeKind {
        /// `dims` = half extents.
        Box,
        /// Along z; `dims` = [radius, half height, unused].
        Cylinder,
        /// Along z; `dims` = [radius, half height of the straight part, unused].
        Capsule,
        /// `dims` = [radius, unused, unused].
        Sphere,
        /// `points` = vertices, xyz after xyz.
        ConvexHull,
    }

    /// A convex shape in its own frame (metres).
    #[derive(Debug, Clone, PartialEq)]
    struct ShapeSpec {
        kind: ShapeKind,
        dims: [f64; 3],
        points: Vec<f64>,
    }

    /// One part of a compound (the bowl): a convex shape and its pose in the compound's frame.
    #[derive(Debug, Clone, PartialEq)]
    struct CompoundChild {
        shape: ShapeSpec,
        local: Pose,
    }

    /// One contact manifold that holds points: the two object ids (a < b), its deepest point on each
    /// object (world frame), the normal on b, the signed distance (< 0: penetration) and the point count.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct ContactPair {
        a: u32,
        b: u32,
        point_on_a: Vec3,
        point_on_b: Vec3,
        normal_on_b: Vec3,
        distance_m: f64,
        num_points: u32,
    }

    /// A rigid body's pose and velocities (world frame).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct BodyState {
        pose: Pose,
        linear_velocity: Vec3,
        angular_velocity: Vec3,
    }

    unsafe extern "C++" {
        include!("parsurg/cpp/bullet_bridge.h");

        type CollisionWorld;
        type DynamicsWorld;

        fn new_collision_world() -> Result<UniquePtr<CollisionWorld>>;
        fn add_object(
            self: Pin<&mut CollisionWorld>,
            shape: &ShapeSpec,
            pose: &Pose,
            group: i32,
        ) -> Result<u32>;
        fn set_pose(self: Pin<&mut CollisionWorld>, id: u32, pose: &Pose) -> Result<()>;
        fn detect(self: Pin<&mut CollisionWorld>) -> Result<Vec<ContactPair>>;
        fn distance(self: &CollisionWorld, a: u32, b: u32, threshold_m: f64) -> Result<f64>;
        fn num_objects(self: &CollisionWorld) -> u32;

        fn new_dynamics_world(gravity: &Vec3) -> Result<UniquePtr<DynamicsWorld>>;
        fn add_static(
            self: Pin<&mut DynamicsWorld>,
            shape: &ShapeSpec,
            pose: &Pose,
            friction: f64,
            restitution: f64,
        ) -> Result<u32>;
        fn add_static_compound(
            self: Pin<&mut DynamicsWorld>,
            children: &[CompoundChild],
            pose: &Pose,
            friction: f64,
            restitution: f64,
        ) -> Result<u32>;
        fn add_dynamic(
            self: Pin<&mut DynamicsWorld>,
            shape: &ShapeSpec,
            pose: &Pose,
            mass_kg: f64,
            friction: f64,
            restitution: f64,
        ) -> Result<u32>;
        fn set_kinematic(self: Pin<&mut DynamicsWorld>, id: u32, kinematic: bool) -> Result<()>;
        fn set_pose(self: Pin<&mut DynamicsWorld>, id: u32, pose: &Pose) -> Result<()>;
        fn step(self: Pin<&mut DynamicsWorld>, dt_secs: f64) -> Result<()>;
        fn body_state(self: &DynamicsWorld, id: u32) -> Result<BodyState>;
        fn num_bodies(self: &DynamicsWorld) -> u32;
    }
}

// SAFETY: each world owns all of its Bullet objects (no globals are touched: contact thresholds are
// set per manifold through the worlds' own dispatchers) and is only used through `&mut` or `&`, so
// moving one between threads is sound. It is not `Sync`: Bullet's const queries are not thread-safe.
unsafe impl Send for ffi::CollisionWorld {}
unsafe impl Send for ffi::DynamicsWorld {}
