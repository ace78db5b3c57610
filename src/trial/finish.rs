//! The end of a trial, whichever deployment ran it: log what is left, let the world settle if the plan
//! ended, publish the summary on `sim/trial` and close the log.

use std::time::{Duration, Instant};

use super::channels::TRIAL;
use super::convert;
use super::error::TrialError;
use super::lockstep::Ending;
use super::logger::TrialLog;
use super::sim_node::{Endoscope, SimNode};
use super::summary::{summarize, SummaryInputs};
use crate::bus::{Lcm, LcmMessage};
use crate::experiment::TrialResult;
use crate::world::sim::CONTROL_PERIOD_UTIME;

/// Sim time after the plan ends during which dropped pieces may come to rest. Chosen: 2 s, several
/// times the ~0.1 s a piece takes to fall from the clearance height and settle.
pub const SETTLE_S: f64 = 2.0;

/// After the lockstep loop: logs what is left, lets the world settle if the plan ended, publishes the
/// summary on `sim/trial` and closes the log.
pub fn finish_trial<E: Endoscope>(
    lcm: &Lcm,
    sim_node: &mut SimNode<E>,
    mut log: Option<TrialLog>,
    ending: &Ending,
    inputs: SummaryInputs<'_>,
) -> Result<TrialResult, TrialError> {
    if let Some(log) = log.as_mut() {
        lcm.handle_pending()?;
        log.drain()?;
    }
    // The plan is over; what it dropped is still falling. Pieces count once they rest in the bowl, so
    // let the world settle (no commands) before counting.
    if matches!(ending, Ending::Plan { .. }) {
        for _ in 0..(SETTLE_S * 1e6 / CONTROL_PERIOD_UTIME as f64).round() as usize {
            sim_node.sim.step()?;
        }
    }
    let summary = summarize(
        &sim_node.sim,
        SummaryInputs {
            max_concurrent_moving_arms: sim_node.max_concurrent_moving_arms,
            ..inputs
        },
    );
    let utime = sim_node.sim.utime();
    let message = convert::trial_summary(&summary, utime, sim_node.run_id);
    lcm.publish(TRIAL, &message.encode())?;
    if let Some(mut log) = log {
        // Over udpm the summary comes back through the network: wait for it (a second at most).
        let until = Instant::now() + Duration::from_secs(1);
        lcm.handle_pending()?;
        while !log.drain()? && Instant::now() < until {
            lcm.handle_timeout(Duration::from_millis(10))?;
        }
        log.close()?;
    }
    Ok(summary)
}
