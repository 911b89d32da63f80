//! Tile coding (the lecture's pointer: Sherstov & Stone 2005, "Function approximation via
//! tile coding"): `num_tilings` grids over the state vector, each offset by a seeded random
//! fraction of a tile per dimension, hashed into a fixed-size table. A state activates one
//! tile per tiling; Q(s, a) is the sum of the active tiles' weights for action a.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::ArmError;

/// Why a tiling read from a file is not one [`TileCoder::new`] could have made.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TilingError {
    /// No tilings, or not one offset row per tiling.
    #[error("tiling has {rows} offset rows for {tilings} tilings")]
    OffsetRows {
        /// Offset rows in the file.
        rows: usize,
        /// `num_tilings` in the file.
        tilings: usize,
    },
    /// An offset row whose length is not the number of tile widths.
    #[error("tiling offsets do not match the state dimension")]
    OffsetDimension,
    /// `memory_bits` outside [4, 28].
    #[error("memory_bits {0} not in [4, 28]")]
    MemoryBits(u32),
    /// A tile width that is zero, negative or not finite.
    #[error("a tile width is not positive")]
    TileWidth,
}

/// The tiling geometry; saved with the weights so an executor reproduces the features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileCoder {
    /// Number of tilings (active tiles per state).
    pub num_tilings: usize,
    /// Tile width per state dimension, in that dimension's unit.
    pub tile_widths: Vec<f64>,
    /// Offset of each tiling per dimension, as a fraction of the tile width in [0, 1).
    pub offsets: Vec<Vec<f64>>,
    /// log2 of the number of hashed tiles per action.
    pub memory_bits: u32,
    /// Salt of the hash (from the seed).
    pub hash_salt: u64,
}

impl TileCoder {
    /// A coder over `tile_widths.len()` dimensions with offsets drawn from `seed`.
    pub fn new(
        num_tilings: usize,
        tile_widths: Vec<f64>,
        memory_bits: u32,
        seed: u64,
    ) -> Result<Self, ArmError> {
        let coder_err = |key, expected: &str, got: String| ArmError::Config {
            key,
            expected: expected.to_owned(),
            got,
        };
        if num_tilings == 0 || num_tilings > 256 {
            return Err(coder_err(
                "num_tilings",
                "in [1, 256]",
                num_tilings.to_string(),
            ));
        }
        if !(4..=28).contains(&memory_bits) {
            return Err(coder_err(
                "memory_bits",
                "in [4, 28]",
                memory_bits.to_string(),
            ));
        }
        if tile_widths.is_empty() || tile_widths.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
            return Err(coder_err(
                "tile_widths",
                "one positive finite width per state dimension",
                format!("{tile_widths:?}"),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let offsets = (0..num_tilings)
            .map(|_| tile_widths.iter().map(|_| rng.random::<f64>()).collect())
            .collect();
        Ok(TileCoder {
            num_tilings,
            tile_widths,
            offsets,
            memory_bits,
            hash_salt: rng.random(),
        })
    }

    /// Hashed tiles per action.
    pub fn memory_size(&self) -> usize {
        1usize << self.memory_bits
    }

    /// Consistency of a coder read from a file.
    pub fn check(&self) -> Result<(), TilingError> {
        if self.num_tilings == 0 || self.offsets.len() != self.num_tilings {
            return Err(TilingError::OffsetRows {
                rows: self.offsets.len(),
                tilings: self.num_tilings,
            });
        }
        if self
            .offsets
            .iter()
            .any(|o| o.len() != self.tile_widths.len())
        {
            return Err(TilingError::OffsetDimension);
        }
        if !(4..=28).contains(&self.memory_bits) {
            return Err(TilingError::MemoryBits(self.memory_bits));
        }
        if self
            .tile_widths
            .iter()
            .any(|w| !(w.is_finite() && *w > 0.0))
        {
            return Err(TilingError::TileWidth);
        }
        Ok(())
    }

    /// Writes the active tile of each tiling for state `x` into `out` (`num_tilings` long).
    /// A non-finite coordinate maps to tile 0 of its dimension (never panics).
    pub fn active_tiles(&self, x: &[f64], out: &mut [usize]) {
        let mask = (self.memory_size() - 1) as u64;
        for (t, (slot, offsets)) in out.iter_mut().zip(&self.offsets).enumerate() {
            let mut h = self.hash_salt ^ (t as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            for ((xi, wi), oi) in x.iter().zip(&self.tile_widths).zip(offsets) {
                let c = (xi / wi + oi).floor();
                let c = if c.is_finite() { c as i64 } else { 0 };
                h = mix(h ^ (c as u64));
            }
            *slot = (h & mask) as usize;
        }
    }
}

/// SplitMix64 finaliser: a fast, well-spread 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearby_states_share_tiles_and_far_ones_do_not() {
        let c = TileCoder::new(8, vec![1.0, 1.0], 16, 1).unwrap();
        let (mut a, mut b, mut f) = ([0; 8], [0; 8], [0; 8]);
        c.active_tiles(&[0.30, 0.30], &mut a);
        c.active_tiles(&[0.35, 0.30], &mut b);
        c.active_tiles(&[5.0, -3.0], &mut f);
        let shared = a.iter().zip(&b).filter(|(x, y)| x == y).count();
        assert!(shared >= 5, "a 0.05-tile move keeps most tiles: {shared}");
        assert_eq!(a.iter().zip(&f).filter(|(x, y)| x == y).count(), 0);
    }

    #[test]
    fn same_seed_same_coder_and_nan_is_safe() {
        let a = TileCoder::new(4, vec![0.5; 3], 10, 9).unwrap();
        assert_eq!(a, TileCoder::new(4, vec![0.5; 3], 10, 9).unwrap());
        assert_ne!(a, TileCoder::new(4, vec![0.5; 3], 10, 10).unwrap());
        let mut out = [0; 4];
        a.active_tiles(&[f64::NAN, 1.0, f64::INFINITY], &mut out);
        assert!(out.iter().all(|t| *t < a.memory_size()));
    }

    #[test]
    fn an_edited_tiling_is_refused_naming_what_does_not_fit() {
        let good = TileCoder::new(4, vec![0.5; 3], 10, 9).unwrap();
        assert_eq!(good.check(), Ok(()));
        let mut cut = good.clone();
        cut.offsets.pop();
        assert_eq!(
            cut.check().unwrap_err().to_string(),
            "tiling has 3 offset rows for 4 tilings"
        );
        let mut bits = good.clone();
        bits.memory_bits = 40;
        assert_eq!(bits.check(), Err(TilingError::MemoryBits(40)));
        assert_eq!(
            bits.check().unwrap_err().to_string(),
            "memory_bits 40 not in [4, 28]"
        );
        let mut width = good;
        width.tile_widths[1] = 0.0;
        assert_eq!(width.check(), Err(TilingError::TileWidth));
    }
}
