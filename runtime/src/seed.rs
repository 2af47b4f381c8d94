//! Seed derivation: one run seed gives every random stream of a run its own,
//! independent seed, so a robot's wind or a monitor's decision noise does not
//! change when another stream draws more or fewer numbers.

/// The random streams of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Robot `id`'s wind gusts.
    Wind(u32),
    /// The decision noise of robot `id`'s HDDM accumulator.
    DecisionNoise(u32),
    /// The noise on robot `id`'s positions as the station sees them.
    PositionNoise(u32),
}

/// The seed of `stream` in a run seeded with `run_seed` (SplitMix64 mixing).
pub fn derive(run_seed: u64, stream: Stream) -> u64 {
    let (tag, id) = match stream {
        Stream::Wind(id) => (1u64, id),
        Stream::DecisionNoise(id) => (2u64, id),
        Stream::PositionNoise(id) => (3u64, id),
    };
    splitmix(splitmix(run_seed ^ splitmix(tag)) ^ u64::from(id))
}

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_are_stable() {
        let a = derive(7, Stream::Wind(1));
        assert_eq!(a, derive(7, Stream::Wind(1)));
        assert_ne!(a, derive(7, Stream::Wind(2)));
        assert_ne!(a, derive(7, Stream::DecisionNoise(1)));
        assert_ne!(a, derive(8, Stream::Wind(1)));
    }
}
