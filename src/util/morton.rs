//! Morton (Z-order) keys of grid cells: sorting points by them runs neighbours in space one
//! after another, so queries into a spatial structure reuse what the last one brought to cache.

use glam::Vec3;

/// Coordinates are kept to 21 bits each (offset so that negative cells sort below positive
/// ones); cells further out wrap, which only costs locality, never correctness.
const AXIS_BITS: u32 = 21;
const AXIS_MASK: u64 = (1 << AXIS_BITS) - 1;

/// Spreads the low 21 bits of `v` so that two zero bits follow each.
#[inline]
fn spread_bits(v: u64) -> u64 {
    let mut x = v & AXIS_MASK;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// The Morton key of the grid cell (side `1 / inv_cell`) that holds `p`.
#[inline]
pub fn morton_cell_key(p: Vec3, inv_cell: f32) -> u64 {
    let c = (p * inv_cell).floor();
    let axis = |v: f32| ((v as i64).wrapping_add(1 << (AXIS_BITS - 1))) as u64;
    spread_bits(axis(c.x)) | (spread_bits(axis(c.y)) << 1) | (spread_bits(axis(c.z)) << 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_keys_interleave_the_cell_coordinates_bit_by_bit() {
        let origin = 1u64 << (AXIS_BITS - 1);
        let key = |x: u64, y: u64, z: u64| {
            let mut k = 0u64;
            for bit in 0..AXIS_BITS {
                k |= ((x >> bit) & 1) << (3 * bit);
                k |= ((y >> bit) & 1) << (3 * bit + 1);
                k |= ((z >> bit) & 1) << (3 * bit + 2);
            }
            k
        };
        for (p, cell) in [
            (Vec3::new(0.5, 0.5, 0.5), (0i64, 0i64, 0i64)),
            (Vec3::new(3.2, -1.5, 7.9), (3, -2, 7)),
            (Vec3::new(-100.0, 250.0, -0.25), (-100, 250, -1)),
        ] {
            let expected = key(
                (origin as i64 + cell.0) as u64,
                (origin as i64 + cell.1) as u64,
                (origin as i64 + cell.2) as u64,
            );
            assert_eq!(morton_cell_key(p, 1.0), expected, "{p:?}");
        }
    }

    #[test]
    fn morton_keys_keep_each_octant_of_a_block_together() {
        // The eight cells of a 2×2×2 block aligned to an even cell have consecutive keys.
        let mut keys: Vec<u64> = (0..8)
            .map(|i| {
                let p = Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32);
                morton_cell_key(p + Vec3::splat(4.5), 1.0)
            })
            .collect();
        keys.sort_unstable();
        assert!(keys.windows(2).all(|w| w[1] == w[0] + 1), "{keys:?}");
    }
}
