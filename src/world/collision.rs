//! Arm-arm collision episodes: any body of one arm penetrating any body of another starts an episode;
//! the next one can start only after every body of the two arms separated by at least 1 mm.

use std::fmt;
use std::str::FromStr;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::bullet::{BodyId, BulletError, CollisionWorld, Contact};
use super::geometry::InstrumentBody;

/// Bodies must separate by this much before a new episode can start (issue 4).
pub const SEPARATION_M: f64 = 0.001;

/// What the sim does when an episode starts: `none` or `stop:SECONDS` in files, JSON and on the
/// command line (`--collision-response`).
///
/// The paper could only count collisions, with no consequence on the arms' motion (Sec. V-A); `none`
/// reproduces that. `stop:SECONDS` halts both arms for that long at each new collision.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum CollisionResponse {
    /// Count the collision and carry on (the paper's simulator).
    #[default]
    None,
    /// Hold both arms still for `pause_secs` of sim time after each collision.
    Stop { pause_secs: f64 },
}

/// A collision response that is neither `none` nor `stop:SECONDS` with SECONDS finite and ≥ 0.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid collision response `{value}`: {reason}")]
pub struct BadCollisionResponse {
    pub value: String,
    pub reason: &'static str,
}

impl fmt::Display for CollisionResponse {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CollisionResponse::None => f.write_str("none"),
            CollisionResponse::Stop { pause_secs } => write!(f, "stop:{pause_secs}"),
        }
    }
}

impl FromStr for CollisionResponse {
    type Err = BadCollisionResponse;

    /// Parses `none` or `stop:SECONDS` (SECONDS finite and ≥ 0).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason| BadCollisionResponse {
            value: s.to_owned(),
            reason,
        };
        if s == "none" {
            return Ok(CollisionResponse::None);
        }
        let Some(secs) = s.strip_prefix("stop:") else {
            return Err(bad("expected `none` or `stop:SECONDS`"));
        };
        let pause_secs: f64 = secs
            .parse()
            .map_err(|_| bad("SECONDS after `stop:` must be a number"))?;
        if !pause_secs.is_finite() || pause_secs < 0.0 {
            return Err(bad("SECONDS must be finite and not negative"));
        }
        Ok(CollisionResponse::Stop { pause_secs })
    }
}

impl Serialize for CollisionResponse {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for CollisionResponse {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// One collision episode between two arms.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionEpisode {
    /// Sim time of the first contact (µs).
    pub start_utime: i64,
    /// Arm names, in layout order.
    pub arms: [String; 2],
    /// The bodies of the deepest first contact, same order as `arms`.
    pub bodies: [InstrumentBody; 2],
    /// Where they first touched (world, m): midway between the two deepest points.
    pub point: Point3<f64>,
    /// Deepest penetration seen during the episode (m).
    pub max_depth_m: f64,
}

/// A collision object of an arm: which arm, which body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmBody {
    pub arm: usize,
    pub body: InstrumentBody,
}

#[derive(Debug, Clone)]
struct PairState {
    arms: (usize, usize),
    /// Index into the episode list while in contact (until separated).
    open_episode: Option<usize>,
}

/// Tracks episodes for every pair of arms.
#[derive(Debug)]
pub struct CollisionTracker {
    /// `objects[id]`: which arm body collision object `id` is.
    objects: Vec<ArmBody>,
    arm_names: Vec<String>,
    pairs: Vec<PairState>,
    episodes: Vec<CollisionEpisode>,
}

impl CollisionTracker {
    pub fn new(objects: Vec<ArmBody>, arm_names: Vec<String>) -> Self {
        let n = arm_names.len();
        let pairs = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|arms| PairState {
                arms,
                open_episode: None,
            })
            .collect();
        Self {
            objects,
            arm_names,
            pairs,
            episodes: Vec::new(),
        }
    }

    pub fn episodes(&self) -> &[CollisionEpisode] {
        &self.episodes
    }

    /// Folds one tick's contacts in. Returns the arm pairs whose episode started now.
    pub fn update(
        &mut self,
        world: &CollisionWorld,
        contacts: &[Contact],
        utime: i64,
    ) -> Result<Vec<(usize, usize)>, BulletError> {
        let mut started = Vec::new();
        for k in 0..self.pairs.len() {
            let (i, j) = self.pairs[k].arms;
            // Deepest penetrating contact between arm i and arm j (contacts are sorted: ties keep the
            // lowest ids).
            let mut deepest: Option<(&Contact, ArmBody, ArmBody)> = None;
            for c in contacts.iter().filter(|c| c.distance_m < 0.0) {
                let (a, b) = (self.objects[c.a.0 as usize], self.objects[c.b.0 as usize]);
                let oriented = if (a.arm, b.arm) == (i, j) {
                    Some((a, b))
                } else if (b.arm, a.arm) == (i, j) {
                    Some((b, a))
                } else {
                    None
                };
                if let Some((bi, bj)) = oriented {
                    if deepest.is_none_or(|d| c.distance_m < d.0.distance_m) {
                        deepest = Some((c, bi, bj));
                    }
                }
            }
            match (self.pairs[k].open_episode, deepest) {
                (None, Some((c, bi, bj))) => {
                    self.episodes.push(CollisionEpisode {
                        start_utime: utime,
                        arms: [self.arm_names[i].clone(), self.arm_names[j].clone()],
                        bodies: [bi.body, bj.body],
                        point: nalgebra::center(&c.point_on_a, &c.point_on_b),
                        max_depth_m: -c.distance_m,
                    });
                    self.pairs[k].open_episode = Some(self.episodes.len() - 1);
                    started.push((i, j));
                }
                (Some(e), Some((c, _, _))) => {
                    let ep = &mut self.episodes[e];
                    ep.max_depth_m = ep.max_depth_m.max(-c.distance_m);
                }
                (Some(_), None) => {
                    if self.separated(world, i, j)? {
                        self.pairs[k].open_episode = None;
                    }
                }
                (None, None) => {}
            }
        }
        Ok(started)
    }

    /// Whether every body of arm `i` is at least [`SEPARATION_M`] from every body of arm `j`.
    fn separated(&self, world: &CollisionWorld, i: usize, j: usize) -> Result<bool, BulletError> {
        let of_arm = |arm: usize| {
            self.objects
                .iter()
                .enumerate()
                .filter(move |(_, o)| o.arm == arm)
                .map(|(id, _)| id)
        };
        for a in of_arm(i) {
            for b in of_arm(j) {
                let d = world.distance(BodyId(a as u32), BodyId(b as u32), SEPARATION_M)?;
                if d < SEPARATION_M {
                    return Ok(false);
                }
            }
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_response_parses_and_prints() {
        assert_eq!(
            "none".parse::<CollisionResponse>().unwrap(),
            CollisionResponse::None
        );
        let stop = "stop:2.5".parse::<CollisionResponse>().unwrap();
        assert_eq!(stop, CollisionResponse::Stop { pause_secs: 2.5 });
        assert_eq!(stop.to_string(), "stop:2.5");
        for bad in ["stop", "stop:", "stop:-1", "stop:inf", "halt:1", ""] {
            let err = bad.parse::<CollisionResponse>().unwrap_err().to_string();
            assert!(err.contains("collision response"), "{bad}: {err}");
        }
    }
}
