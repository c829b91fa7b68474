//! The per-vehicle random stream: xoshiro256++ seeded through SplitMix64.
//!
//! Every vehicle owns one stream, so results never depend on how vehicles are spread over threads.

/// A small, fast, reproducible generator (xoshiro256++). Not cryptographic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    pub(crate) s: [u64; 4],
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// The stream of `seed`: equal seeds give equal streams.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng { s }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = (self.s[0].wrapping_add(self.s[3]))
            .rotate_left(23)
            .wrapping_add(self.s[0]);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [lo, hi] (inclusive).
    pub fn int_inclusive(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % ((hi - lo + 1) as u64)) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Standard normal by Marsaglia and Tsang's ziggurat (128 layers): a table look-up and a
    /// multiply in about 98 % of the draws, so several times cheaper than [`Rng::normal`]. The
    /// plant's noise processes draw from it (every step of every vehicle draws a dozen).
    #[inline]
    pub fn fast_normal(&mut self) -> f64 {
        let t = ziggurat();
        let hz = self.next_u64() as u32 as i32;
        let iz = (hz & 127) as usize;
        if (hz as i64).abs() < t.k[iz] as i64 {
            return hz as f64 * t.w[iz];
        }
        self.ziggurat_tail(hz, iz, t)
    }

    #[cold]
    fn ziggurat_tail(&mut self, mut hz: i32, mut iz: usize, t: &Ziggurat) -> f64 {
        loop {
            let x = hz as f64 * t.w[iz];
            if iz == 0 {
                // The base layer's tail beyond R: Marsaglia's exponential rejection.
                loop {
                    let x = -(1.0 - self.uniform()).ln() / ZIGGURAT_R;
                    let y = -(1.0 - self.uniform()).ln();
                    if y + y >= x * x {
                        return if hz > 0 {
                            ZIGGURAT_R + x
                        } else {
                            -ZIGGURAT_R - x
                        };
                    }
                }
            }
            if t.f[iz] + self.uniform() * (t.f[iz - 1] - t.f[iz]) < (-0.5 * x * x).exp() {
                return x;
            }
            hz = self.next_u64() as u32 as i32;
            iz = (hz & 127) as usize;
            if (hz as i64).abs() < t.k[iz] as i64 {
                return hz as f64 * t.w[iz];
            }
        }
    }
}

/// The right end of the ziggurat's base layer (128 layers).
const ZIGGURAT_R: f64 = 3.442619855899;
/// The area of each layer.
const ZIGGURAT_V: f64 = 9.91256303526217e-3;

/// The ziggurat's tables (Marsaglia and Tsang, 2000): layer thresholds, widths, densities.
struct Ziggurat {
    k: [u32; 128],
    w: [f64; 128],
    f: [f64; 128],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLES: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let m1 = 2147483648.0;
        let (mut dn, mut tn) = (ZIGGURAT_R, ZIGGURAT_R);
        let q = ZIGGURAT_V / (-0.5 * dn * dn).exp();
        let mut t = Ziggurat {
            k: [0; 128],
            w: [0.0; 128],
            f: [0.0; 128],
        };
        t.k[0] = ((dn / q) * m1) as u32;
        t.k[1] = 0;
        t.w[0] = q / m1;
        t.w[127] = dn / m1;
        t.f[0] = 1.0;
        t.f[127] = (-0.5 * dn * dn).exp();
        for i in (1..=126).rev() {
            dn = (-2.0 * (ZIGGURAT_V / dn + (-0.5 * dn * dn).exp()).ln()).sqrt();
            t.k[i + 1] = ((dn / tn) * m1) as u32;
            tn = dn;
            t.f[i] = (-0.5 * dn * dn).exp();
            t.w[i] = dn / m1;
        }
        t
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_unit_interval() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut c = Rng::new(8);
        let mut differs = false;
        for _ in 0..1000 {
            let (x, y, z) = (a.uniform(), b.uniform(), c.uniform());
            assert_eq!(x, y);
            assert!((0.0..1.0).contains(&x));
            differs |= x != z;
        }
        assert!(differs);
    }

    /// The ziggurat's draws have the standard normal's moments and tails.
    #[test]
    fn fast_normal_is_standard_normal() {
        let mut r = Rng::new(3);
        let n = 2_000_000;
        let (mut m1, mut m2, mut m4, mut tail3, mut tail1) = (0.0, 0.0, 0.0, 0u32, 0u32);
        for _ in 0..n {
            let x = r.fast_normal();
            m1 += x;
            m2 += x * x;
            m4 += x * x * x * x;
            tail3 += (x.abs() > 3.0) as u32;
            tail1 += (x > 1.0) as u32;
        }
        let nf = n as f64;
        assert!((m1 / nf).abs() < 3e-3, "mean {}", m1 / nf);
        assert!((m2 / nf - 1.0).abs() < 4e-3, "variance {}", m2 / nf);
        assert!((m4 / nf - 3.0).abs() < 3e-2, "fourth moment {}", m4 / nf);
        // P(|x| > 3) = 0.0026998, P(x > 1) = 0.158655.
        assert!((tail3 as f64 / nf - 0.0026998).abs() < 2.5e-4);
        assert!((tail1 as f64 / nf - 0.158655).abs() < 1.5e-3);
    }
}
