//! Seeded, reproducible randomness: the one RNG type of the workspace (scene
//! generation, actuation noise, the random baseline, the native engine's
//! sampler) and the derivation of seeds for episodes, runs and steps.
//!
//! `SplitMix64` (Steele, Lea, Flood 2014): the sequence is fixed by the seed on
//! every platform and release, which is what byte-identical episodes need; no
//! external crate's version policy can change it under us. Seeds are passed
//! in, never taken from a global: a run's seed gives each episode its seed
//! ([`derive_seed`]), and a policy derives one per decision step from it.

/// A seeded `SplitMix64` generator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng { state: seed }
    }

    /// A generator derived from a seed and a stream label, so that streams
    /// (suite, episode index, noise) do not overlap.
    pub fn derive(seed: u64, label: &str, index: u64) -> Rng {
        let mut r = Rng::new(mix(seed, label, index));
        r.next_u64();
        r
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform index in 0..n (n > 0).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// A fair coin.
    pub fn coin(&mut self) -> bool {
        self.next_u64() & 1 == 1
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.index(items.len())]
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(1e-12);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Shuffles a slice in place (Fisher–Yates).
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.index(i + 1);
            items.swap(i, j);
        }
    }
}

/// The seed of stream `index` labelled `label` under `seed` (an episode's
/// seed for a run, a decision step's seed for an episode): well mixed, so
/// neighbouring indices give unrelated seeds.
pub fn derive_seed(seed: u64, label: &str, index: u64) -> u64 {
    Rng::derive(seed, label, index).next_u64()
}

fn mix(seed: u64, label: &str, index: u64) -> u64 {
    // FNV-1a of the label.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    seed ^ h.rotate_left(17) ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_is_fixed_by_the_seed() {
        // SplitMix64 reference output for seed 0.
        let mut r = Rng::new(0);
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn derived_seeds_differ_by_label_and_index_and_repeat() {
        let a = derive_seed(1, "step", 0);
        assert_eq!(a, derive_seed(1, "step", 0));
        assert_ne!(a, derive_seed(1, "step", 1));
        assert_ne!(a, derive_seed(2, "step", 0));
        assert_ne!(a, derive_seed(1, "run", 0));
    }

    #[test]
    fn unit_is_in_range() {
        let mut r = Rng::new(7);
        for _ in 0..1000 {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
        }
    }
}
