//! Ground beyond a tilted plane (issue 16): steps, ramps and random bumps on the floor, as a
//! height above the floor's plane at each point of it (floor frame, metres).
//!
//! The height is evaluated where it is needed (each foot's and hull point's contact), exactly:
//! a height field with no grid to sample, so its resolution is finer than any cell (the issue
//! asks for 1 cm or finer). Each feature starts at a line on the floor (`at`, and the direction
//! `heading` it rises towards) and is zero behind it, so ground ahead of the robot does not move
//! the feet it already stands on. The features add up; [`Terrain::clear`] makes the floor flat
//! again (as does a reset of the plant).

use hexapod_types::{SimControl, terrain_kind};
use serde::{Deserialize, Serialize};

/// The most features a terrain holds; adding one more drops the oldest.
pub const MAX_FEATURES: usize = 16;

/// One feature of the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Feature {
    /// `height_m` higher (negative: lower) beyond the line.
    Step {
        /// A point of the edge, floor frame (x, y), metres.
        at_m: [f64; 2],
        /// The direction across the edge, rad from floor x (towards the raised side).
        heading_rad: f64,
        /// The step's height, metres.
        height_m: f64,
    },
    /// Rising linearly by `height_m` over `length_m` beyond the line, level after it.
    Ramp {
        /// A point of the ramp's foot, floor frame, metres.
        at_m: [f64; 2],
        /// The direction up the ramp, rad from floor x.
        heading_rad: f64,
        /// Its rise, metres.
        height_m: f64,
        /// Its length along `heading_rad`, metres.
        length_m: f64,
    },
    /// Random bumps beyond the line: smooth value noise of amplitude `height_m` (every point
    /// within +-`height_m`) on a lattice of `length_m` cells, from `seed`, fading in over the
    /// first cell.
    Bumps {
        /// A point of the line they start at, floor frame, metres.
        at_m: [f64; 2],
        /// The direction into the bumps, rad from floor x.
        heading_rad: f64,
        /// Their amplitude, metres.
        height_m: f64,
        /// Their lattice's cell, metres.
        length_m: f64,
        /// Which bumps.
        seed: u32,
    },
}

impl Feature {
    /// The feature a [`hexapod_types::sim_command::TERRAIN`] message asks for: `Ok(None)` for
    /// flat, `Err(kind)` for a kind that is not in [`terrain_kind`] (validity is
    /// [`Feature::is_valid`]'s).
    pub fn from_control(c: &SimControl) -> Result<Option<Feature>, u8> {
        let (at_m, heading_rad, height_m, length_m) = (
            c.terrain_at_m,
            c.terrain_heading_rad,
            c.terrain_height_m,
            c.terrain_length_m,
        );
        Ok(Some(match c.terrain {
            terrain_kind::FLAT => return Ok(None),
            terrain_kind::STEP => Feature::Step {
                at_m,
                heading_rad,
                height_m,
            },
            terrain_kind::RAMP => Feature::Ramp {
                at_m,
                heading_rad,
                height_m,
                length_m,
            },
            terrain_kind::BUMPS => Feature::Bumps {
                at_m,
                heading_rad,
                height_m,
                length_m,
                seed: c.terrain_seed,
            },
            other => return Err(other),
        }))
    }

    /// Whether every number is finite and the lengths positive (a feature that is not is
    /// refused by [`Terrain::add`]).
    pub fn is_valid(&self) -> bool {
        let ok = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            Feature::Step {
                at_m,
                heading_rad,
                height_m,
            } => ok(&[at_m[0], at_m[1], heading_rad, height_m]),
            Feature::Ramp {
                at_m,
                heading_rad,
                height_m,
                length_m,
            }
            | Feature::Bumps {
                at_m,
                heading_rad,
                height_m,
                length_m,
                ..
            } => ok(&[at_m[0], at_m[1], heading_rad, height_m, length_m]) && length_m > 1e-3,
        }
    }

    /// The feature's height at floor point `(x, y)`, metres.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let along = |at: [f64; 2], heading: f64| {
            let (s, c) = heading.sin_cos();
            (x - at[0]) * c + (y - at[1]) * s
        };
        match *self {
            Feature::Step {
                at_m,
                heading_rad,
                height_m,
            } => {
                if along(at_m, heading_rad) >= 0.0 {
                    height_m
                } else {
                    0.0
                }
            }
            Feature::Ramp {
                at_m,
                heading_rad,
                height_m,
                length_m,
            } => height_m * (along(at_m, heading_rad) / length_m).clamp(0.0, 1.0),
            Feature::Bumps {
                at_m,
                heading_rad,
                height_m,
                length_m,
                seed,
            } => {
                let d = along(at_m, heading_rad);
                if d <= 0.0 {
                    return 0.0;
                }
                let fade = smooth((d / length_m).min(1.0));
                fade * height_m * value_noise(x / length_m, y / length_m, seed)
            }
        }
    }
}

/// The ground on the floor: the features, summed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Terrain {
    features: Vec<Feature>,
}

impl Terrain {
    /// A flat floor.
    pub fn flat() -> Self {
        Self::default()
    }

    /// Whether the floor is its plane.
    pub fn is_flat(&self) -> bool {
        self.features.is_empty()
    }

    /// The features, oldest first.
    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// Adds `feature` (the oldest goes beyond [`MAX_FEATURES`]); false, and nothing added, for a
    /// feature that is not valid ([`Feature::is_valid`]).
    pub fn add(&mut self, feature: Feature) -> bool {
        if !feature.is_valid() {
            return false;
        }
        if self.features.len() == MAX_FEATURES {
            self.features.remove(0);
        }
        self.features.push(feature);
        true
    }

    /// Back to flat.
    pub fn clear(&mut self) {
        self.features.clear();
    }

    /// The ground's height above the floor's plane at floor point `(x, y)`, metres.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.features.iter().map(|f| f.height_at(x, y)).sum()
    }
}

/// Smoothstep: 0 at 0, 1 at 1, flat at both ends.
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// A lattice point's value in -1..=1, from a hash of its coordinates and the seed (splitmix64's
/// finaliser: every bit of the input moves the output).
fn lattice(ix: i64, iy: i64, seed: u32) -> f64 {
    let mut z = (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ u64::from(seed).wrapping_mul(0x1656_67B1_9E37_79F9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Value noise at `(u, v)` lattice units: the four corners' values, blended with smoothstep
/// weights (continuous, within -1..=1).
fn value_noise(u: f64, v: f64, seed: u32) -> f64 {
    let (fu, fv) = (u.floor(), v.floor());
    let (ix, iy) = (fu as i64, fv as i64);
    let (tu, tv) = (smooth(u - fu), smooth(v - fv));
    let a = lattice(ix, iy, seed);
    let b = lattice(ix + 1, iy, seed);
    let c = lattice(ix, iy + 1, seed);
    let d = lattice(ix + 1, iy + 1, seed);
    let top = a + (b - a) * tu;
    let bottom = c + (d - c) * tu;
    top + (bottom - top) * tv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_its_height_beyond_its_edge_in_every_direction() {
        for k in 0..8 {
            let heading = f64::from(k) * std::f64::consts::FRAC_PI_4;
            let mut t = Terrain::flat();
            assert!(t.add(Feature::Step {
                at_m: [0.3, -0.1],
                heading_rad: heading,
                height_m: 0.03,
            }));
            let (s, c) = heading.sin_cos();
            let at = |d: f64| t.height_at(0.3 + d * c, -0.1 + d * s);
            assert_eq!(at(-0.001), 0.0);
            assert_eq!(at(0.0), 0.03);
            assert_eq!(at(0.5), 0.03);
            // along the edge it does not change
            assert_eq!(
                t.height_at(0.3 - 0.2 * s + 0.01 * c, -0.1 + 0.2 * c + 0.01 * s),
                0.03
            );
        }
    }

    #[test]
    fn a_ramp_rises_linearly_over_its_length_and_a_down_step_is_negative() {
        let mut t = Terrain::flat();
        t.add(Feature::Ramp {
            at_m: [0.0, 0.0],
            heading_rad: 0.0,
            height_m: 0.05,
            length_m: 0.5,
        });
        assert_eq!(t.height_at(-0.1, 0.0), 0.0);
        assert!((t.height_at(0.25, 0.3) - 0.025).abs() < 1e-12);
        assert_eq!(t.height_at(0.9, 0.0), 0.05);
        t.add(Feature::Step {
            at_m: [0.6, 0.0],
            heading_rad: 0.0,
            height_m: -0.02,
        });
        assert!((t.height_at(0.7, 0.0) - 0.03).abs() < 1e-12);
        t.clear();
        assert!(t.is_flat());
        assert_eq!(t.height_at(0.7, 0.0), 0.0);
    }

    #[test]
    fn bumps_stay_within_their_amplitude_are_continuous_and_follow_their_seed() {
        let bumps = |seed| Feature::Bumps {
            at_m: [0.0, 0.0],
            heading_rad: 0.0,
            height_m: 0.02,
            length_m: 0.05,
            seed,
        };
        let (a, b) = (bumps(1), bumps(2));
        let (mut lo, mut hi, mut differ) = (0.0f64, 0.0f64, 0);
        for i in 0..400 {
            for j in -50..50 {
                let (x, y) = (f64::from(i) * 0.0025, f64::from(j) * 0.0025);
                let h = a.height_at(x, y);
                assert!(h.abs() <= 0.02 + 1e-12, "{h} at {x}, {y}");
                lo = lo.min(h);
                hi = hi.max(h);
                // a millimetre further never jumps (the smoothstep blend is continuous)
                assert!((a.height_at(x + 0.001, y) - h).abs() < 0.0015);
                differ += usize::from((b.height_at(x, y) - h).abs() > 1e-6);
            }
        }
        // the bumps use their amplitude, both ways, and another seed is other ground
        assert!(lo < -0.01 && hi > 0.01, "{lo}..{hi}");
        assert!(differ > 30_000, "{differ}");
        assert_eq!(a.height_at(-0.01, 0.0), 0.0, "nothing behind the line");
    }

    #[test]
    fn features_that_are_not_finite_are_refused_and_the_oldest_goes_first() {
        let mut t = Terrain::flat();
        assert!(!t.add(Feature::Step {
            at_m: [f64::NAN, 0.0],
            heading_rad: 0.0,
            height_m: 0.01,
        }));
        assert!(!t.add(Feature::Ramp {
            at_m: [0.0, 0.0],
            heading_rad: 0.0,
            height_m: 0.01,
            length_m: 0.0,
        }));
        assert!(t.is_flat());
        for k in 0..MAX_FEATURES + 1 {
            t.add(Feature::Step {
                at_m: [k as f64, 0.0],
                heading_rad: 0.0,
                height_m: 0.001,
            });
        }
        assert_eq!(t.features().len(), MAX_FEATURES);
        assert_eq!(t.height_at(0.5, 0.0), 0.0, "the step at 0 went first");
    }
}
