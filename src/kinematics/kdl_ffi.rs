//! The cxx bridge to `cpp/kdl_bridge.{h,cc}`: plain data across, nothing else.
//! Only `kinematics::chain` uses it; no KDL or cxx type leaves that module.

#[cxx::bridge(namespace = "parsurg::kdl")]
pub(crate) mod ffi {
    /// One modified-DH (Craig) row with the dVRK's joint offset and limits (rad or m).
    #[derive(Debug, Clone, Copy)]
    struct DhJoint {
        alpha: f64,
        a: f64,
        theta: f64,
        d: f64,
        prismatic: bool,
        offset: f64,
        qmin: f64,
        qmax: f64,
    }

    /// A homogeneous transform, row-major 4×4.
    #[derive(Debug, Clone, Copy)]
    struct Pose {
        m: [f64; 16],
    }

    /// What a KDL position-IK solver returned: its status code (< 0 failure) and its last joints.
    #[derive(Debug, Clone)]
    struct IkOutcome {
        status: i32,
        q: Vec<f64>,
    }

    unsafe extern "C++" {
        include!("parsurg/cpp/kdl_bridge.h");

        type KdlChain;

        fn new_kdl_chain(joints: &[DhJoint], tip_from_last: &Pose) -> Result<UniquePtr<KdlChain>>;
        fn fk(self: &KdlChain, q: &[f64]) -> Result<Pose>;
        fn link_frames_into(self: &KdlChain, q: &[f64], out: &mut [Pose]) -> Result<()>;
        fn jacobian(self: &KdlChain, q: &[f64]) -> Result<Vec<f64>>;
        fn ik_nr_jl(
            self: &KdlChain,
            goal: &Pose,
            seed: &[f64],
            max_iterations: u32,
            eps: f64,
        ) -> Result<IkOutcome>;
        fn ik_lma(
            self: &KdlChain,
            goal: &Pose,
            seed: &[f64],
            max_iterations: u32,
            eps: f64,
        ) -> Result<IkOutcome>;
    }
}

// SAFETY: a KdlChain owns its KDL chain and solvers and touches no global or thread-local state, so
// moving it to another thread is sound. It is not Sync: its `const` methods reuse solver scratch state.
unsafe impl Send for ffi::KdlChain {}
