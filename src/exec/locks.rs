//! Resource locks for shared places (the bowl area): one holder at a time, waiting arms queued first
//! come first served (requests in one microstep arrive in document order), never granted twice.

use std::collections::{BTreeMap, VecDeque};

use super::action::Arm;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LockError {
    #[error("{arm} asked for `{resource}` again while it already holds it")]
    AlreadyHeld { resource: String, arm: Arm },
    #[error("{arm} asked for `{resource}` again while it is already waiting for it")]
    AlreadyQueued { resource: String, arm: Arm },
    #[error("{arm} released `{resource}`, which it neither holds nor waits for")]
    NotHeld { resource: String, arm: Arm },
}

/// What an acquire or release did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LockChange {
    /// `arm` now holds the resource (raise `RESOURCE.granted.ARM`).
    Granted(Arm),
    /// `arm` waits at this 0-based place in the queue.
    Queued { arm: Arm, place: usize },
    /// The holder let go; no one was waiting.
    Freed,
    /// A waiting arm withdrew its request.
    Withdrawn(Arm),
}

#[derive(Debug, Clone, Default)]
struct Lock {
    holder: Option<Arm>,
    waiting: VecDeque<Arm>,
}

/// Every resource lock of one run, by name.
#[derive(Debug, Clone, Default)]
pub struct Locks {
    locks: BTreeMap<String, Lock>,
}

impl Locks {
    /// Grants the resource to `arm` if free, else queues the request behind earlier ones.
    pub fn acquire(&mut self, resource: &str, arm: Arm) -> Result<LockChange, LockError> {
        let lock = self.locks.entry(resource.to_owned()).or_default();
        if lock.holder == Some(arm) {
            return Err(LockError::AlreadyHeld {
                resource: resource.into(),
                arm,
            });
        }
        if lock.waiting.contains(&arm) {
            return Err(LockError::AlreadyQueued {
                resource: resource.into(),
                arm,
            });
        }
        if lock.holder.is_none() {
            lock.holder = Some(arm);
            Ok(LockChange::Granted(arm))
        } else {
            lock.waiting.push_back(arm);
            Ok(LockChange::Queued {
                arm,
                place: lock.waiting.len() - 1,
            })
        }
    }

    /// Frees the resource held by `arm` and grants it to the first waiting arm, or withdraws `arm`'s
    /// queued request. Returns what changed (a grant to the next arm, if any, comes first).
    pub fn release(&mut self, resource: &str, arm: Arm) -> Result<Vec<LockChange>, LockError> {
        let not_held = || LockError::NotHeld {
            resource: resource.into(),
            arm,
        };
        let lock = self.locks.get_mut(resource).ok_or_else(not_held)?;
        if lock.holder == Some(arm) {
            lock.holder = lock.waiting.pop_front();
            return Ok(match lock.holder {
                Some(next) => vec![LockChange::Granted(next)],
                None => vec![LockChange::Freed],
            });
        }
        match lock.waiting.iter().position(|a| *a == arm) {
            Some(i) => {
                lock.waiting.remove(i);
                Ok(vec![LockChange::Withdrawn(arm)])
            }
            None => Err(not_held()),
        }
    }

    /// The arm holding the resource, if any.
    pub fn holder(&self, resource: &str) -> Option<Arm> {
        self.locks.get(resource).and_then(|l| l.holder)
    }

    /// The arms waiting for the resource, first in line first.
    pub fn waiting(&self, resource: &str) -> Vec<Arm> {
        self.locks
            .get(resource)
            .map(|l| l.waiting.iter().copied().collect())
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waiting_arms_are_served_in_request_order() {
        let psm3: Arm = "PSM3".parse().unwrap();
        let mut locks = Locks::default();
        assert_eq!(
            locks.acquire("bowl", Arm::PSM2).unwrap(),
            LockChange::Granted(Arm::PSM2)
        );
        assert_eq!(
            locks.acquire("bowl", psm3).unwrap(),
            LockChange::Queued {
                arm: psm3,
                place: 0
            }
        );
        assert_eq!(
            locks.acquire("bowl", Arm::PSM1).unwrap(),
            LockChange::Queued {
                arm: Arm::PSM1,
                place: 1
            }
        );
        assert_eq!(
            locks.release("bowl", Arm::PSM2).unwrap(),
            [LockChange::Granted(psm3)]
        );
        assert_eq!(locks.holder("bowl"), Some(psm3));
        assert_eq!(
            locks.release("bowl", psm3).unwrap(),
            [LockChange::Granted(Arm::PSM1)]
        );
        assert_eq!(
            locks.release("bowl", Arm::PSM1).unwrap(),
            [LockChange::Freed]
        );
        assert_eq!(locks.holder("bowl"), None);
    }

    #[test]
    fn never_granted_twice() {
        let mut locks = Locks::default();
        locks.acquire("bowl", Arm::PSM1).unwrap();
        assert!(matches!(
            locks.acquire("bowl", Arm::PSM1),
            Err(LockError::AlreadyHeld { .. })
        ));
        locks.acquire("bowl", Arm::PSM2).unwrap();
        assert!(matches!(
            locks.acquire("bowl", Arm::PSM2),
            Err(LockError::AlreadyQueued { .. })
        ));
        assert_eq!(locks.holder("bowl"), Some(Arm::PSM1));
        assert_eq!(locks.waiting("bowl"), [Arm::PSM2]);
    }

    #[test]
    fn releases_are_checked_and_can_withdraw() {
        let mut locks = Locks::default();
        assert!(matches!(
            locks.release("bowl", Arm::PSM1),
            Err(LockError::NotHeld { .. })
        ));
        locks.acquire("bowl", Arm::PSM1).unwrap();
        locks.acquire("bowl", Arm::PSM2).unwrap();
        assert_eq!(
            locks.release("bowl", Arm::PSM2).unwrap(),
            [LockChange::Withdrawn(Arm::PSM2)]
        );
        assert_eq!(
            locks.release("bowl", Arm::PSM1).unwrap(),
            [LockChange::Freed]
        );
        assert!(locks.waiting("bowl").is_empty());
    }
}
