//! One run seed, many independent named random streams.
//!
//! Every stage of a run (M-AIRL, the demo planner, proposals, mappings, samplers, …) draws from
//! its own stream, named after the stage, so that two runs with the same seed are identical and
//! changing how much one stage draws does not shift any other stage's numbers. Work split over
//! iterations or threads takes [`Seeds::substream`] by a stable index (the iteration, the
//! candidate block, the seed of a sweep), never by thread id, so results do not depend on the
//! thread count.
//!
//! Derivation (fixed, platform-independent; changing it changes every run):
//! 1. `h = FNV-1a 64(name as UTF-8 bytes)` (offset basis `0xcbf29ce484222325`, prime
//!    `0x100000001b3`);
//! 2. `s = mix(run_seed ^ FAMILY) ^ h`, where `mix` is the SplitMix64 finaliser and `FAMILY` is
//!    `0` for [`Seeds::stream`] and `0x5355_4253_5452_4541` ("SUBSTREA") for
//!    [`Seeds::substream`], so a name's substreams never coincide with its stream;
//! 3. the ChaCha8 key is four successive SplitMix64 outputs from state `s`, little-endian;
//! 4. the ChaCha stream number is `0` for a stream and `index` for a substream.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Domain separator between the key of `stream(name)` and that of `substream(name, _)`.
const SUBSTREAM_FAMILY: u64 = 0x5355_4253_5452_4541;

/// The seed of a run, from which every named random stream is derived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Seeds {
    run_seed: u64,
}

impl Seeds {
    /// The streams of run `run_seed`.
    pub fn new(run_seed: u64) -> Self {
        Seeds { run_seed }
    }

    /// The run seed everything derives from.
    pub fn run_seed(&self) -> u64 {
        self.run_seed
    }

    /// The stream called `name`: the same seed and name always give the same numbers.
    pub fn stream(&self, name: &str) -> ChaCha8Rng {
        ChaCha8Rng::from_seed(chacha_key(self.run_seed, 0, name))
    }

    /// Stream number `index` of the family `name` (per iteration, per candidate block, …);
    /// independent of [`Seeds::stream`]`(name)` and of every other index.
    pub fn substream(&self, name: &str, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(chacha_key(self.run_seed, SUBSTREAM_FAMILY, name));
        rng.set_stream(index);
        rng
    }
}

fn chacha_key(run_seed: u64, family: u64, name: &str) -> [u8; 32] {
    let mut state = splitmix64_mix(run_seed ^ family) ^ fnv1a64(name.as_bytes());
    let mut key = [0u8; 32];
    for word in key.chunks_exact_mut(8) {
        word.copy_from_slice(&splitmix64_next(&mut state).to_le_bytes());
    }
    key
}

/// FNV-1a, 64-bit: a hash that stays the same across platforms and compiler releases (the
/// standard library's does not promise to), for stream names and for keys that name
/// directories.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// One step of the SplitMix64 generator.
fn splitmix64_next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    splitmix64_mix(*state)
}

/// The SplitMix64 output finaliser: a bijective 64-bit mix.
fn splitmix64_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // The first outputs of SplitMix64 seeded with 0, as in the reference implementation.
        let mut state = 0;
        assert_eq!(splitmix64_next(&mut state), 0xe220_a839_7b1d_cdaf);
        assert_eq!(splitmix64_next(&mut state), 0x6e78_9e6a_a1b9_65f4);
    }
}
