//! Random streams derived from `(seed, stream, iteration, episode)`.
//!
//! A run is a pure function of its configuration and seed: every random draw comes from a
//! stream whose key names what it is for, never from a thread, a worker count or the order
//! in which messages arrive.

use rand::SeedableRng;

/// The generator behind every stream: ChaCha8, portable and reproducible across platforms.
pub type StreamRng = rand_chacha::ChaCha8Rng;

/// What a random stream is used for; part of its key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u64)]
pub enum Stream {
    /// Contexts sampled by the curriculum in an iteration.
    Contexts = 1,
    /// Controller parameters sampled by the policy for one episode.
    Theta = 2,
    /// The environment's own noise in one episode.
    Episode = 3,
    /// Evaluation contexts drawn from the target distribution.
    EvalContexts = 4,
    /// Evaluation parameters of one evaluation episode.
    EvalEpisode = 5,
    /// The environment's noise in one evaluation episode (shared by the sampled and the
    /// greedy evaluation of the same context).
    EvalNoise = 6,
    /// Contexts from the target distribution whose mean features C-REPS uses as
    /// `E_mu[phi(c)]`.
    FeatureMean = 7,
    /// Target samples `c2 ~ mu` of the transport plan of `sprl-wasserstein` (appendix A.7),
    /// per update.
    TargetPairs = 8,
}

/// SplitMix64 finaliser: a bijective mixer of 64-bit words.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The stream for `(seed, stream, iteration, episode)`.
///
/// Iterations are signed: the batches that pre-fill the sample buffer before the first
/// update have negative iteration numbers (`-(buffer - 1) ..= -1`).
///
/// ```
/// use rand::Rng;
/// use sprl_core::seed::{stream, Stream};
/// let a: f64 = stream(1, Stream::Theta, 3, 7).random();
/// let b: f64 = stream(1, Stream::Theta, 3, 7).random();
/// assert_eq!(a, b);
/// ```
pub fn stream(seed: u64, kind: Stream, iteration: i64, episode: u64) -> StreamRng {
    let mut key = [0u8; 32];
    let words = [
        mix(seed ^ 0x5350_524c),
        mix(kind as u64),
        mix((iteration as u64).wrapping_add(0x9e37_79b9_7f4a_7c15)),
        mix(episode.wrapping_add(0x2545_f491_4f6c_dd1d)),
    ];
    for (chunk, w) in key.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&w.to_le_bytes());
    }
    StreamRng::from_seed(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_by_every_key_component() {
        let base: u64 = stream(1, Stream::Theta, 2, 3).random();
        assert_ne!(base, stream(2, Stream::Theta, 2, 3).random::<u64>());
        assert_ne!(base, stream(1, Stream::Episode, 2, 3).random::<u64>());
        assert_ne!(base, stream(1, Stream::Theta, 3, 3).random::<u64>());
        assert_ne!(base, stream(1, Stream::Theta, 2, 4).random::<u64>());
        assert_eq!(base, stream(1, Stream::Theta, 2, 3).random::<u64>());
    }
}
