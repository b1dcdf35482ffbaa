//! The Owen-scrambled Sobol sequence in one and two dimensions, with a shuffled sample order
//! (Burley 2020, "Practical hash-based Owen scrambling"; the scrambling hash is pbrt-v4's
//! `FastOwenScrambler`).
//!
//! Only the first two Sobol dimensions are ever used: every 1D or 2D dimension slot of a path
//! ([`super::sampler`]) takes its own Owen-scrambled copy of them, with its sample order
//! shuffled by a nested uniform scramble of the index in reversed-bit order. Shuffling keeps
//! the net property — an Owen scramble of the index (read as a fraction) maps every aligned
//! block of `2ᵏ` indices onto an aligned block of `2ᵏ`, and every aligned block of the Sobol
//! sequence is a (0,k,2)-net in its first two dimensions — while decorrelating the slots from
//! one another (padding by shuffled (0,2)-sequences, as pbrt-v4's `PaddedSobolSampler`).

/// Generator matrix of Sobol dimension 1 (primitive polynomial x + 1), column `k` for index
/// bit `k`; dimension 0 is the bit reversal of the index (van der Corput).
const SOBOL_DIM1: [u32; 32] = {
    let mut columns = [0u32; 32];
    let mut v = 1u32 << 31;
    let mut k = 0;
    while k < 32 {
        columns[k] = v;
        v ^= v >> 1;
        k += 1;
    }
    columns
};

/// Dimension 1 of the bytes of an index, bit-reversed (the order the scramble works in):
/// `SOBOL_DIM1_BYTES[b][v]` is the XOR of the reversed columns of byte `b`'s set bits in `v`.
/// A shuffled index has all 32 bits random, so four table look-ups replace a loop over up to
/// 32 bits on every draw.
const SOBOL_DIM1_BYTES: [[u32; 256]; 4] = {
    let mut tables = [[0u32; 256]; 4];
    let mut b = 0;
    while b < 4 {
        let mut v = 0;
        while v < 256 {
            let mut y = 0u32;
            let mut k = 0;
            while k < 8 {
                if v >> k & 1 != 0 {
                    y ^= SOBOL_DIM1[8 * b + k].reverse_bits();
                }
                k += 1;
            }
            tables[b][v] = y;
            v += 1;
        }
        b += 1;
    }
    tables
};

/// The unscrambled first two Sobol coordinates of `index`, as 32-bit fixed-point fractions.
#[inline]
pub fn sobol_pair_bits(index: u32) -> [u32; 2] {
    [
        index.reverse_bits(),
        sobol_dim1_reversed(index).reverse_bits(),
    ]
}

/// Sobol dimension 1 of `index`, bit-reversed.
#[inline]
fn sobol_dim1_reversed(index: u32) -> u32 {
    let [b0, b1, b2, b3] = index.to_le_bytes();
    SOBOL_DIM1_BYTES[0][b0 as usize]
        ^ SOBOL_DIM1_BYTES[1][b1 as usize]
        ^ SOBOL_DIM1_BYTES[2][b2 as usize]
        ^ SOBOL_DIM1_BYTES[3][b3 as usize]
}

/// A nested uniform (Owen) scramble of the fixed-point fraction `v`: each bit is flipped by a
/// hash of `seed` and the bits above it, so every elementary interval maps onto one of the
/// same size (pbrt-v4's `FastOwenScrambler`, which works on the reversed bits).
#[inline]
pub fn owen_scramble(v: u32, seed: u32) -> u32 {
    owen_scramble_reversed(v.reverse_bits(), seed).reverse_bits()
}

/// [`owen_scramble`] on a bit-reversed fraction, returning it bit-reversed: the hash works in
/// that order, where the draws below keep their values (x86 has no bit reversal instruction).
#[inline]
fn owen_scramble_reversed(mut v: u32, seed: u32) -> u32 {
    v ^= v.wrapping_mul(0x3d20_adea);
    v = v.wrapping_add(seed);
    v = v.wrapping_mul((seed >> 16) | 1);
    v ^= v.wrapping_mul(0x0552_6c56);
    v ^= v.wrapping_mul(0x53a2_2864);
    v
}

/// Converts a 32-bit fraction to a float in [0, 1): the top 24 bits, so it never rounds to 1.
#[inline]
pub fn fraction_to_f32(v: u32) -> f32 {
    (v >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Three 32-bit scramble seeds (index shuffle, x, y) from a well-mixed 64-bit key: its two
/// halves and the high half of its product with an odd constant (one multiply, where a
/// further hash per draw would cost as much as the rest of the draw).
#[inline]
fn seeds_of(key: u64) -> [u32; 3] {
    [
        key as u32,
        (key >> 32) as u32,
        (key.wrapping_mul(0xD6E8_FEB8_6659_FD93) >> 32) as u32,
    ]
}

/// Sample `index` of the shuffled, Owen-scrambled 2D Sobol sequence keyed by `key` (a hash:
/// its bits seed the scrambles directly), as 32-bit fractions. Any aligned block of `2ᵏ` indices is a (0,k,2)-net.
#[inline]
pub fn scrambled_sobol_2d_bits(index: u32, key: u64) -> [u32; 2] {
    let [shuffle, sx, sy] = seeds_of(key);
    let shuffled = owen_scramble(index, shuffle);
    // Dimension 0 is the reversed index, so its reversed form is the index itself.
    let x = owen_scramble_reversed(shuffled, sx).reverse_bits();
    let y = owen_scramble_reversed(sobol_dim1_reversed(shuffled), sy).reverse_bits();
    [x, y]
}

/// Sample `index` of the shuffled, Owen-scrambled 1D Sobol (van der Corput) sequence keyed by
/// `key`, as a 32-bit fraction. Any aligned block of `2ᵏ` indices has one point in each
/// interval of length `2⁻ᵏ`.
#[inline]
pub fn scrambled_sobol_1d_bits(index: u32, key: u64) -> u32 {
    let [shuffle, sx, _] = seeds_of(key);
    owen_scramble_reversed(owen_scramble(index, shuffle), sx).reverse_bits()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether points (as fractions) form a (0,k,2)-net: for every split `a + b = k`, each of
    /// the `2ᵏ` elementary boxes `2⁻ᵃ × 2⁻ᵇ` holds exactly one point.
    fn is_02_net(points: &[[u32; 2]], k: u32) -> bool {
        assert_eq!(points.len(), 1 << k);
        (0..=k).all(|a| {
            let b = k - a;
            let mut seen = vec![false; 1 << k];
            points.iter().all(|p| {
                let ix = if a == 0 { 0 } else { p[0] >> (32 - a) };
                let iy = if b == 0 { 0 } else { p[1] >> (32 - b) };
                let cell = ((ix << b) | iy) as usize;
                !std::mem::replace(&mut seen[cell], true)
            })
        })
    }

    #[test]
    fn unscrambled_sobol_pairs_are_02_nets_in_every_aligned_block() {
        for k in 0..=10u32 {
            for block in 0..4u32 {
                let points: Vec<_> = (0..1u32 << k)
                    .map(|i| sobol_pair_bits((block << k) + i))
                    .collect();
                assert!(is_02_net(&points, k), "k = {k}, block {block}");
            }
        }
    }

    #[test]
    fn shuffled_scrambled_sobol_pairs_are_02_nets_in_every_aligned_block() {
        for key in [0u64, 1, 0xDEAD_BEEF, u64::MAX] {
            for k in 0..=10u32 {
                for block in [0u32, 1, 5, 1000] {
                    let points: Vec<_> = (0..1u32 << k)
                        .map(|i| scrambled_sobol_2d_bits((block << k) + i, key))
                        .collect();
                    assert!(is_02_net(&points, k), "key {key}, k = {k}, block {block}");
                }
            }
        }
    }

    #[test]
    fn shuffled_scrambled_sobol_1d_stratifies_every_aligned_block() {
        for key in [3u64, 77, 0x1234_5678_9ABC] {
            for k in 0..=12u32 {
                let mut seen = vec![false; 1 << k];
                for i in 0..1u32 << k {
                    let v = scrambled_sobol_1d_bits((7 << k) + i, key);
                    let cell = if k == 0 { 0 } else { (v >> (32 - k)) as usize };
                    assert!(
                        !std::mem::replace(&mut seen[cell], true),
                        "key {key}, k {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn owen_scramble_is_a_bijection_preserving_leading_bit_prefixes() {
        // Two fractions sharing their first m bits still share m bits after scrambling (the
        // scramble of each bit depends on the bits above it only).
        let seed = 0x9E37_79B9;
        for (a, b, m) in [
            (0x8000_0000u32, 0x8000_0001u32, 31),
            (0x1234_0000, 0x1234_FFFF, 16),
        ] {
            let (sa, sb) = (owen_scramble(a, seed), owen_scramble(b, seed));
            assert_eq!(sa >> (32 - m), sb >> (32 - m));
            assert_ne!(sa, sb);
        }
        let mut seen = std::collections::HashSet::new();
        for v in 0..1u32 << 16 {
            assert!(seen.insert(owen_scramble(v << 16, seed) >> 16));
        }
    }

    #[test]
    fn different_keys_give_uncorrelated_sequences() {
        // Pearson correlation r of one coordinate between the sequences of two keys (two
        // pixels, or two slots of one pixel) over n points, for many pairs of keys. Each point
        // is uniform over the keys and the keys' scrambles are independent, so E[r] = 0: the
        // mean of the m correlations must lie within 5 standard errors, the standard error
        // taken from their own spread. The spread itself is not that of independent
        // sequences, 1/(n−1): every slot stratifies every aligned pair of samples, so the
        // leading bits of two slots agree or disagree pairwise, as if there were n/2
        // independent pairs — at most 2/(n−1) (here about 1.6/(n−1)); more would mean the
        // scrambles of different keys depend on each other.
        let n = 256u32;
        let pairs = 400u64;
        let to_f = |v: u32| fraction_to_f32(v) as f64 - 0.5;
        let mut correlations = Vec::new();
        for p in 0..pairs {
            let (ka, kb) = (
                crate::util::hash_u64s(&[p, 1]),
                crate::util::hash_u64s(&[p, 2]),
            );
            for dim in 0..3 {
                let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
                for i in 0..n {
                    let (a, b) = if dim < 2 {
                        (
                            scrambled_sobol_2d_bits(i, ka)[dim],
                            scrambled_sobol_2d_bits(i, kb)[dim],
                        )
                    } else {
                        (
                            scrambled_sobol_1d_bits(i, ka),
                            scrambled_sobol_1d_bits(i, kb),
                        )
                    };
                    let (a, b) = (to_f(a), to_f(b));
                    sab += a * b;
                    saa += a * a;
                    sbb += b * b;
                }
                correlations.push(sab / (saa * sbb).sqrt());
            }
        }
        let m = correlations.len() as f64;
        let mean = correlations.iter().sum::<f64>() / m;
        let var = correlations.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (m - 1.0);
        assert!(
            mean.abs() < 5.0 * (var / m).sqrt(),
            "mean correlation {mean}, standard error {}",
            (var / m).sqrt()
        );
        let independent = 1.0 / (n as f64 - 1.0);
        assert!(
            var <= 2.0 * independent,
            "variance of the correlation {var}, independent sequences {independent}"
        );
    }
}
