//! The arms of a layout as the coordination and the schedule see them (shared by the benches).

use parsurg::kinematics::Psm;
use parsurg::skills::coordination::ArmKinematics;
use parsurg::world::Layout;

/// Each arm's kinematics: its arm file's dVRK model at the layout's RCM pose.
pub fn layout_kinematics(layout: &Layout) -> Vec<ArmKinematics> {
    layout
        .arms
        .iter()
        .map(|a| {
            let psm = Psm::load(&a.arm_file).expect("arm file loads");
            ArmKinematics::new(&a.name, psm, a.world_from_rcm)
        })
        .collect()
}
