//! Seeded lattice hashing and the turbulence `T_k` of the method.
//!
//! Every random quantity of every texture is a pure function of an integer lattice cell and a
//! seed, through [`hash`]: no sequential random number generator exists anywhere, so the output
//! does not depend on thread count or vertex order.

/// A 64-bit hash of a lattice cell, a seed and a stream number (splitmix64 finaliser over a
/// combination with distinct odd constants). Distinct streams give independent values for the
/// same cell.
#[inline]
pub fn hash(cell: [i64; 3], seed: u64, stream: u64) -> u64 {
    let mut h =
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93);
    h ^= (cell[0] as u64).wrapping_mul(0x8CB9_2BA7_2F3D_8DD7);
    h = mix(h);
    h ^= (cell[1] as u64).wrapping_mul(0xA076_1D64_78BD_642F);
    h = mix(h);
    h ^= (cell[2] as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB);
    mix(h)
}

#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform value in `[0, 1)` from a hash (53 high bits).
#[inline]
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform value in `[-1, 1)` from a hash.
#[inline]
pub fn signed(h: u64) -> f64 {
    2.0 * unit(h) - 1.0
}

/// Quintic fade `6t⁵ − 15t⁴ + 10t³`: C² interpolation weights in `[0, 1]`.
#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// `T_1`: value noise on the integer lattice, seeded. Values at lattice points are uniform in
/// `[-1, 1)`; between them they are interpolated with quintic fades (convex weights), so the
/// result is C² and always within `[-1, 1]`.
#[inline]
pub fn value_noise(p: [f64; 3], seed: u64) -> f64 {
    let i = p.map(crate::lattice::floor);
    let f = [p[0] - i[0], p[1] - i[1], p[2] - i[2]];
    let w = f.map(fade);
    let c = i.map(|c| c as i64);
    let corner =
        |dx: i64, dy: i64, dz: i64| signed(hash([c[0] + dx, c[1] + dy, c[2] + dz], seed, 0));
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let x00 = lerp(corner(0, 0, 0), corner(1, 0, 0), w[0]);
    let x10 = lerp(corner(0, 1, 0), corner(1, 1, 0), w[0]);
    let x01 = lerp(corner(0, 0, 1), corner(1, 0, 1), w[0]);
    let x11 = lerp(corner(0, 1, 1), corner(1, 1, 1), w[0]);
    lerp(lerp(x00, x10, w[1]), lerp(x01, x11, w[1]), w[2])
}

/// `T_k`: `k` octaves of [`value_noise`], octave `i` at frequency `2^i` and amplitude `2^-i`,
/// divided by the sum of the amplitudes so the result stays within `[-1, 1]`. Each octave uses
/// its own seed stream (no lattice alignment between octaves).
#[inline]
pub fn turbulence(p: [f64; 3], octaves: u32, seed: u64) -> f64 {
    let (mut sum, mut norm, mut amp, mut freq) = (0.0, 0.0, 1.0, 1.0);
    for i in 0..octaves.max(1) {
        let q = p.map(|c| c * freq);
        sum += amp
            * value_noise(
                q,
                seed.wrapping_add(0x51_7CC1_B727_220A_u64.wrapping_mul(i as u64)),
            );
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_hits_lattice_values_and_stays_bounded() {
        for i in -3..3 {
            let v = value_noise([i as f64, 2.0, -5.0], 7);
            assert_eq!(v, signed(hash([i, 2, -5], 7, 0)));
        }
        let mut lo: f64 = 0.0;
        let mut hi: f64 = 0.0;
        for k in 0..20000 {
            let p = [
                k as f64 * 0.0137,
                (k as f64 * 0.711).sin() * 9.0,
                k as f64 * -0.0031,
            ];
            let t = turbulence(p, 5, 3);
            assert!((-1.0..=1.0).contains(&t));
            lo = lo.min(t);
            hi = hi.max(t);
        }
        assert!(lo < -0.3 && hi > 0.3, "noise should not be flat: {lo} {hi}");
    }

    #[test]
    fn noise_is_continuous_across_cell_faces() {
        for k in 0..200 {
            let y = k as f64 * 0.05;
            let a = value_noise([3.0 - 1e-9, y, 0.3], 11);
            let b = value_noise([3.0 + 1e-9, y, 0.3], 11);
            assert!((a - b).abs() < 1e-7);
        }
    }

    #[test]
    fn seeds_and_streams_differ() {
        assert_ne!(hash([1, 2, 3], 0, 0), hash([1, 2, 3], 1, 0));
        assert_ne!(hash([1, 2, 3], 0, 0), hash([1, 2, 3], 0, 1));
        assert_ne!(hash([1, 2, 3], 0, 0), hash([3, 2, 1], 0, 0));
    }
}
