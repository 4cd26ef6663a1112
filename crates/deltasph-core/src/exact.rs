//! Exact summation of `f64` values: the global sums of a run (energies, powers, probes) do not
//! depend on the order of their terms, so any thread count, partition or rank count gives the
//! same bits (docs/physics.md §12).
//!
//! [`ExactSum`] is a fixed-point accumulator that spans the whole `f64` range: a finite double
//! is m·2^(q−1074) with an integer m < 2⁵³ and 0 ≤ q ≤ 2045, so it is an integer multiple of
//! 2^−1074 and fits a 2100-bit two's-complement integer. The integer is stored as 67 "digits"
//! of 32 bits, each in an `i64`, so that an addition touches three digits without a carry and
//! 2³⁰ additions fit before the carries must be propagated ([`ExactSum::normalize`]). Adding
//! two accumulators is digit-wise integer addition: associative and commutative, which is what
//! makes the sum independent of the order (and lets ranks combine their sums as integers).
//!
//! Non-finite terms are kept aside in an ordinary `f64` (a NaN or an infinity among the terms
//! makes the result NaN or that infinity, as a plain sum would).

/// Digits of 32 bits (2045 + 53 bits of the largest term, plus room for carries).
pub const DIGITS: usize = 67;
const LIMIT: u32 = 1 << 30;
const MASK: u64 = 0xFFFF_FFFF;

/// An exact sum of `f64` terms (see the module documentation).
#[derive(Clone, PartialEq, Eq, Debug)]
pub struct ExactSum {
    digit: [i64; DIGITS],
    adds: u32,
    /// The sum of the non-finite terms (0 if there are none), as bits for `Eq`.
    special: u64,
}

impl Default for ExactSum {
    fn default() -> Self {
        Self {
            digit: [0; DIGITS],
            adds: 0,
            special: 0,
        }
    }
}

/// 2^e as an `f64` (0 below the smallest subnormal, ∞ above the largest finite power).
fn pow2(e: i32) -> f64 {
    if e > 1023 {
        f64::INFINITY
    } else if e >= -1022 {
        f64::from_bits(((e + 1023) as u64) << 52)
    } else if e >= -1074 {
        f64::from_bits(1u64 << (e + 1074))
    } else {
        0.0
    }
}

impl ExactSum {
    /// An empty sum (zero).
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one term.
    #[inline]
    pub fn add(&mut self, x: f64) {
        if x == 0.0 {
            return;
        }
        let bits = x.to_bits();
        let e = ((bits >> 52) & 0x7FF) as usize;
        if e == 0x7FF {
            self.special = (f64::from_bits(self.special) + x).to_bits();
            return;
        }
        let mut m = bits & ((1u64 << 52) - 1);
        let q = if e > 0 {
            m |= 1u64 << 52;
            e - 1
        } else {
            0
        };
        let (k, s) = (q >> 5, q & 31);
        let v = (m as u128) << s;
        let lo = (v as u64 & MASK) as i64;
        let mid = ((v >> 32) as u64 & MASK) as i64;
        let hi = (v >> 64) as i64;
        if bits >> 63 == 0 {
            self.digit[k] += lo;
            self.digit[k + 1] += mid;
            self.digit[k + 2] += hi;
        } else {
            self.digit[k] -= lo;
            self.digit[k + 1] -= mid;
            self.digit[k + 2] -= hi;
        }
        self.adds += 1;
        if self.adds >= LIMIT {
            self.normalize();
        }
    }

    /// Add every term of `xs`.
    pub fn extend(&mut self, xs: impl IntoIterator<Item = f64>) {
        for x in xs {
            self.add(x);
        }
    }

    /// The exact sum of two sums.
    pub fn merge(&mut self, o: &ExactSum) {
        if o.adds == 0 && o.special == 0 && o.digit.iter().all(|&d| d == 0) {
            return;
        }
        let mut o = o.clone();
        if self.adds as u64 + o.adds as u64 + 2 >= LIMIT as u64 {
            self.normalize();
            o.normalize();
        }
        for (a, b) in self.digit.iter_mut().zip(o.digit.iter()) {
            *a += b;
        }
        self.adds += o.adds + 1;
        if o.special != 0 {
            self.special = (f64::from_bits(self.special) + f64::from_bits(o.special)).to_bits();
        }
    }

    /// Propagate the carries: digits 0..66 in [0, 2³²), the top one signed. The representation
    /// of a value is then unique.
    pub fn normalize(&mut self) {
        for k in 0..DIGITS - 1 {
            let c = self.digit[k] >> 32;
            self.digit[k] -= c << 32;
            self.digit[k + 1] += c;
        }
        self.adds = 0;
    }

    /// The digits in normalized form (for an integer reduction across ranks: the digit-wise
    /// sum of the normalized digits of several sums is the digits of their sum).
    pub fn digits(&self) -> ([i64; DIGITS], f64) {
        let mut s = self.clone();
        s.normalize();
        (s.digit, f64::from_bits(s.special))
    }

    /// The sum whose digits (as from [`Self::digits`], possibly summed) are `d`.
    pub fn from_digits(d: [i64; DIGITS], special: f64) -> Self {
        let mut s = Self {
            digit: d,
            adds: 1,
            special: special.to_bits(),
        };
        s.normalize();
        s
    }

    /// The sum as an `f64`: within one ulp of the exact value (the digits are added from the
    /// most significant one), and a function of the exact value only, so of the terms but not
    /// of their order.
    pub fn value(&self) -> f64 {
        if self.special != 0 {
            return f64::from_bits(self.special);
        }
        let mut s = self.clone();
        s.normalize();
        let negative = s.digit[DIGITS - 1] < 0;
        if negative {
            for d in s.digit.iter_mut() {
                *d = -*d;
            }
            s.normalize();
        }
        let mut r = 0.0f64;
        for k in (0..DIGITS).rev() {
            let d = s.digit[k];
            if d != 0 {
                r += d as f64 * pow2(32 * k as i32 - 1074);
            }
        }
        if negative { -r } else { r }
    }
}

impl FromIterator<f64> for ExactSum {
    fn from_iter<I: IntoIterator<Item = f64>>(it: I) -> Self {
        let mut s = Self::default();
        s.extend(it);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (no dependency for the tests of this module).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / (1u64 << 53) as f64
    }

    #[test]
    fn exact_where_floating_point_sums_are_not() {
        let s: ExactSum = [1e100, 1.0, -1e100].into_iter().collect();
        assert_eq!(s.value(), 1.0);
        let s: ExactSum = [0.1, 0.2, -0.3].into_iter().collect();
        // the exact sum of the three doubles (not 0: 0.1 + 0.2 − 0.3 in exact arithmetic of
        // their binary values is 2^-54 · 1 ... computed here with i128 at the scale 2^-60)
        let scaled = |x: f64| (x * 2f64.powi(60)) as i128;
        let exact = scaled(0.1) + scaled(0.2) - scaled(0.3);
        assert_eq!(s.value(), exact as f64 / 2f64.powi(60));
        // subnormals and the largest doubles
        let tiny = f64::from_bits(1);
        let s: ExactSum = [tiny, tiny, tiny].into_iter().collect();
        assert_eq!(s.value(), 3.0 * tiny);
        let s: ExactSum = [f64::MAX, -f64::MAX, 2.5].into_iter().collect();
        assert_eq!(s.value(), 2.5);
        let s: ExactSum = [f64::MAX, f64::MAX].into_iter().collect();
        assert_eq!(s.value(), f64::INFINITY);
        let s: ExactSum = [-3.25, 1.0].into_iter().collect();
        assert_eq!(s.value(), -2.25);
        assert_eq!(ExactSum::new().value(), 0.0);
    }

    #[test]
    fn independent_of_order_and_grouping() {
        let mut seed = 7;
        let xs: Vec<f64> = (0..20_000)
            .map(|k| {
                let u = lcg(&mut seed) - 0.5;
                u * 10f64.powi((k % 40) - 20)
            })
            .collect();
        let forward: ExactSum = xs.iter().copied().collect();
        let backward: ExactSum = xs.iter().rev().copied().collect();
        assert_eq!(forward.value().to_bits(), backward.value().to_bits());
        // in groups of any size, merged in any order
        for group in [1, 7, 1000, 3333] {
            let mut parts: Vec<ExactSum> = xs
                .chunks(group)
                .map(|c| c.iter().copied().collect())
                .collect();
            parts.reverse();
            let mut total = ExactSum::new();
            for p in &parts {
                total.merge(p);
            }
            assert_eq!(total.value().to_bits(), forward.value().to_bits());
            // through the digits (an integer reduction across ranks)
            let mut d = [0i64; DIGITS];
            for p in &parts {
                let (pd, _) = p.digits();
                for k in 0..DIGITS {
                    d[k] += pd[k];
                }
            }
            let via = ExactSum::from_digits(d, 0.0);
            assert_eq!(via.value().to_bits(), forward.value().to_bits());
        }
        // and it is the sum (to the accuracy of a compensated sum of the same terms)
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for &x in &xs {
            let y = x - c;
            let t = s + y;
            c = (t - s) - y;
            s = t;
        }
        assert!((forward.value() - s).abs() <= 4.0 * f64::EPSILON * s.abs());
    }

    #[test]
    fn many_terms_carry_correctly() {
        // 3·2³⁰ terms would take a while: check the normalization with large digits instead
        let mut s = ExactSum::new();
        for _ in 0..100_000 {
            s.add(4294967295.0);
            s.add(-0.5);
        }
        assert_eq!(s.value(), 100_000.0 * 4294967294.5);
        s.normalize();
        assert_eq!(s.value(), 100_000.0 * 4294967294.5);
    }

    #[test]
    fn non_finite_terms_propagate() {
        let s: ExactSum = [1.0, f64::NAN].into_iter().collect();
        assert!(s.value().is_nan());
        let s: ExactSum = [1.0, f64::INFINITY].into_iter().collect();
        assert_eq!(s.value(), f64::INFINITY);
        let s: ExactSum = [f64::INFINITY, f64::NEG_INFINITY].into_iter().collect();
        assert!(s.value().is_nan());
    }
}
