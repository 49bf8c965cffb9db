//! Support shared by the library's unit tests (compiled only for them).

/// A seeded xorshift64 stream of uniform samples: each call `uniform(lo, hi)` of the returned
/// closure gives the next sample in [lo, hi), the same sequence for the same seed.
pub(crate) fn uniform(mut seed: u64) -> impl FnMut(f64, f64) -> f64 {
    move |lo, hi| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}
