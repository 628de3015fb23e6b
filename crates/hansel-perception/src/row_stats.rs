//! The row statistics of the floor model: a row's median D_r (Eq. row_ema) and its MAD,
//! exactly as numpy's `median` of the row's values and of their absolute deviations
//! from that median, computed in f32 as the reference's float32 arrays are.
//!
//! Depth from an RGB-D sensor is quantised: the TUM layout stores integer units of
//! 1/5000 m, and both the TUM reader and the simulator produce `q as f32 * (1/5000)`.
//! Such values order as their integers `q` do, so a row's median and MAD can be counted
//! in a histogram of `q` instead of selected: a window of `BINS` units around where
//! the row was last seen, plus counts below and above it. Each value is checked to be
//! exactly `q * (1/5000)`; if one is not (a sensor with another depth scale, unquantised
//! test input) or the answer falls outside the window, the row takes the exact
//! selection path instead, so the result never depends on the path taken.

use hansel_core::is_valid_depth;
use hansel_core::tum::TUM_DEPTH_FACTOR;

/// Histogram window, units of 0.2 mm: 0.82 m around the row's last median.
const BINS: usize = 4096;
/// Bins per block of the coarse level (the median walk skips empty blocks).
const BLOCK: usize = 64;

/// Median (numpy's) of the values in `buf`, reordering it. Values are positive finite
/// f32 stored as their bit patterns, which order as the values do.
pub(crate) fn median_bits(buf: &mut [u32]) -> Option<f32> {
    let n = buf.len();
    if n == 0 {
        return None;
    }
    let k = (n - 1) / 2;
    let (_, a, right) = buf.select_nth_unstable(k);
    let a = f32::from_bits(*a);
    let b = if n % 2 == 0 {
        right.iter().copied().min().map(f32::from_bits).unwrap_or(a)
    } else {
        a
    };
    Some(0.5 * (a + b))
}

/// Median and MAD of positive finite values by selection (the general path).
fn select_stats(scratch: &mut [u32]) -> Option<(f32, f32)> {
    let med = median_bits(scratch)?;
    for v in scratch.iter_mut() {
        *v = (f32::from_bits(*v) - med).abs().to_bits();
    }
    Some((med, median_bits(scratch).unwrap_or(0.0)))
}

/// Reusable buffers of the row statistics; sized once, allocation-free afterwards.
#[derive(Clone, Debug)]
pub(crate) struct RowStats {
    /// Four histograms of `BINS + 1` bins each, the last one the trash bin of values
    /// outside the window (the first holds the merged counts).
    hist: Vec<u16>,
    /// Each value's bin, from the classifying pass.
    idx: Vec<u16>,
    blocks: Vec<u16>,
    scratch: Vec<u32>,
    inv: f32,
}

impl RowStats {
    pub(crate) fn new(max_values: usize) -> RowStats {
        RowStats {
            hist: vec![0; 4 * (BINS + 1)],
            idx: vec![0; max_values],
            blocks: vec![0; BINS / BLOCK],
            scratch: Vec::with_capacity(max_values),
            // As the TUM reader and the simulator compute it, in f32.
            inv: 1.0 / TUM_DEPTH_FACTOR as f32,
        }
    }

    /// Median and MAD (numpy's, in f32) of the valid depths among every `stride`-th
    /// value of `row`, `None` without any; `hint` is where the row's median was last
    /// (metres), if known. Also returns the number of valid values.
    pub(crate) fn stats(
        &mut self,
        row: &[f32],
        stride: usize,
        hint: Option<f32>,
    ) -> (Option<(f32, f32)>, usize) {
        let stride = stride.max(1);
        let Some(&first) = row.iter().step_by(stride).find(|z| is_valid_depth(**z)) else {
            return (None, 0);
        };
        // Two passes over the row, into the window centred where the row was last (or
        // on its first value). The first, branch-free and vectorised, classifies every
        // value: its bin (or the trash bin past the window), the quantisation check and
        // the counts. The second only counts bins, in turn into four histograms, so
        // that runs of equal depths (a near floor row is a handful of bins) do not
        // serialise on one counter; they are summed over the bins in use.
        let centre = hint.filter(|h| h.is_finite()).unwrap_or(first);
        let lo = (centre * TUM_DEPTH_FACTOR as f32) as i32 - (BINS / 2) as i32;
        let m = row.len().div_ceil(stride);
        if self.idx.len() < m {
            self.idx.resize(m, 0);
        }
        let idx = &mut self.idx[..m];
        let Pass {
            n,
            below,
            mismatch,
            b0,
            b1,
        } = classify(row, stride, lo, self.inv, idx);
        let (ha, rest) = self.hist.split_at_mut(BINS + 1);
        let (hb, rest) = rest.split_at_mut(BINS + 1);
        let (hc, hd) = rest.split_at_mut(BINS + 1);
        let mut quads = idx.chunks_exact(4);
        for p in &mut quads {
            ha[p[0] as usize] = ha[p[0] as usize].wrapping_add(1);
            hb[p[1] as usize] = hb[p[1] as usize].wrapping_add(1);
            hc[p[2] as usize] = hc[p[2] as usize].wrapping_add(1);
            hd[p[3] as usize] = hd[p[3] as usize].wrapping_add(1);
        }
        for &b in quads.remainder() {
            ha[b as usize] = ha[b as usize].wrapping_add(1);
        }
        let (b0, b1) = (b0 as usize, b1.max(0) as usize);
        if b0 <= b1 {
            let r = b0..=b1;
            for (((a, b), c), d) in ha[r.clone()]
                .iter_mut()
                .zip(&mut hb[r.clone()])
                .zip(&mut hc[r.clone()])
                .zip(&mut hd[r])
            {
                *a = a.wrapping_add(*b).wrapping_add(*c).wrapping_add(*d);
                (*b, *c, *d) = (0, 0, 0);
            }
        }
        for h in [&mut *ha, hb, hc, hd] {
            h[BINS] = 0;
        }
        let quantised = mismatch == 0;
        let mut result = None;
        if b0 <= b1 {
            if quantised && n < u16::MAX as usize {
                let mut inside = 0usize;
                for blk in b0 / BLOCK..=b1 / BLOCK {
                    let r = blk * BLOCK..(blk + 1) * BLOCK;
                    let c: u16 = self.hist[r].iter().sum();
                    self.blocks[blk] = c;
                    inside += c as usize;
                }
                result = self.solve_histogram(lo, n, below, n - below - inside, b0, b1);
                self.blocks[b0 / BLOCK..=b1 / BLOCK].fill(0);
            }
            self.hist[b0..=b1].fill(0);
        }
        if result.is_none() {
            self.scratch.clear();
            self.scratch.extend(
                row.iter()
                    .step_by(stride)
                    .filter(|z| is_valid_depth(**z))
                    .map(|z| z.to_bits()),
            );
            result = select_stats(&mut self.scratch);
        }
        (result, n)
    }

    /// The median and MAD from the histogram, whose bins in use are `b0..=b1`.
    fn solve_histogram(
        &self,
        lo: i32,
        n: usize,
        below: usize,
        above: usize,
        b0: usize,
        b1: usize,
    ) -> Option<(f32, f32)> {
        let inside = n - below - above;
        let (k1, k2) = ((n - 1) / 2, n / 2);
        if below > k1 || below + inside <= k2 {
            return None;
        }
        // The k1-th and k2-th values (0-based) of the whole row.
        let nth = |k: usize| -> usize {
            let mut seen = below;
            let mut blk = b0 / BLOCK;
            while seen + self.blocks[blk] as usize <= k {
                seen += self.blocks[blk] as usize;
                blk += 1;
            }
            let mut b = blk * BLOCK;
            loop {
                seen += self.hist[b] as usize;
                if seen > k {
                    return b;
                }
                b += 1;
            }
        };
        let (ba, bb) = (nth(k1), nth(k2));
        let val = |b: usize| (lo + b as i32) as f32 * self.inv;
        let med = 0.5 * (val(ba) + val(bb));
        // Deviations |z - med| in f32 grow away from the median on either side: merge
        // the two sides outward, a whole bin (equal values, equal deviations) at a time,
        // and stop at ranks k1 and k2 of the deviations. Left side: bins at or below
        // the median value; right side: above it. On a tie the left bin goes first.
        let split = if val(bb) <= med { bb } else { ba };
        // Bins below b0 and above b1 are empty: the sides end there.
        let hist = &self.hist[..=b1];
        let b0 = b0 as isize;
        let mut l = split as isize; // next left bin to take
        let mut r = split + 1; // next right bin to take
        let mut rank = 0usize; // deviations taken so far
        let mut d1 = None;
        loop {
            // Next non-empty bin on each side.
            while l >= b0 && hist[l as usize] == 0 {
                l -= 1;
            }
            while r <= b1 && hist[r] == 0 {
                r += 1;
            }
            let dl = (l >= b0).then(|| (val(l as usize) - med).abs());
            let dr = (r <= b1).then(|| (val(r) - med).abs());
            // Values outside the window deviate more than anything inside on their side;
            // once a side with such values is exhausted, its next value is unknown.
            let left_open = l < b0 && below > 0;
            let right_open = r > b1 && above > 0;
            let take_left = match (dl, dr) {
                (Some(a), Some(b)) => a <= b,
                (Some(_), None) if !right_open => true,
                (None, Some(_)) if !left_open => false,
                _ => return None,
            };
            let (d, count) = if take_left {
                let c = hist[l as usize];
                l -= 1;
                (dl.unwrap_or(0.0), c as usize)
            } else {
                let c = hist[r];
                r += 1;
                (dr.unwrap_or(0.0), c as usize)
            };
            // This bin holds ranks rank..rank + count.
            let end = rank + count;
            if d1.is_none() && k1 < end {
                d1 = Some(d);
            }
            if k2 < end {
                let a = d1.unwrap_or(d);
                return Some((med, 0.5 * (a + d)));
            }
            rank = end;
        }
    }
}

/// What the classifying pass counted: valid values, values below the window, the OR
/// of the quantisation mismatches, and the first and last window bin in use (`b0 =
/// BINS`, `b1 = -1` when none is).
struct Pass {
    n: usize,
    below: usize,
    mismatch: u32,
    b0: i32,
    b1: i32,
}

/// One value: its bin index (`BINS` for the trash bin), whether it counts as valid,
/// whether it lies below the window, its quantisation mismatch, and its window bin or
/// -1. Branch-free, so the pass over a row vectorises.
///
/// Rounds z * 5000 to an integer with the 1.5 * 2^23 trick (no float-to-int
/// conversion): below 2^22 units the result is the nearest integer, which for a
/// quantised depth q / 5000 is q (its error is under 2^-23 q). Valid depths (finite
/// and positive) below 800 m are binned; valid but larger ones are counted and force
/// the selection path (mismatch 1); invalid ones are ignored.
#[inline(always)]
fn classify_one(z: f32, lo: i32, inv: f32) -> (u32, u32, u32, u32, i32) {
    const MAGIC: f32 = 12_582_912.0;
    const MAX_BITS: u32 = 0x4448_0000; // 800.0 m, well below 2^22 units
    let bits = z.to_bits();
    let small = bits.wrapping_sub(1) < MAX_BITS - 1;
    let valid = bits.wrapping_sub(1) < 0x7f7f_ffff;
    let q = ((z * TUM_DEPTH_FACTOR as f32 + MAGIC).to_bits() as i32)
        .wrapping_sub(MAGIC.to_bits() as i32);
    // Bits equal exactly when the values are (both positive and finite).
    let mm = if small {
        (q as f32 * inv).to_bits() ^ bits
    } else {
        valid as u32
    };
    let b = q.wrapping_sub(lo);
    let inside = small & ((b as u32) < BINS as u32);
    let below = small & (b < 0);
    let idx = if inside { b as u32 } else { BINS as u32 };
    (
        idx,
        valid as u32,
        below as u32,
        mm,
        if inside { b } else { -1 },
    )
}

#[inline(always)]
fn classify_impl<const S: usize>(row: &[f32], lo: i32, inv: f32, idx: &mut [u16]) -> Pass {
    let full = row.len() / S;
    let (mut n, mut below, mut mismatch, mut b0, mut b1) = (0u32, 0u32, 0u32, BINS as u32, -1i32);
    let body = &row[..full * S];
    for (i, d) in body.chunks_exact(S).zip(idx.iter_mut()) {
        let (k, v, bl, mm, b) = classify_one(i[0], lo, inv);
        *d = k as u16;
        n += v;
        below += bl;
        mismatch |= mm;
        b0 = b0.min(k);
        b1 = b1.max(b);
    }
    // A last partial stride still holds one value.
    if full * S < row.len() {
        let (k, v, bl, mm, b) = classify_one(row[full * S], lo, inv);
        idx[full] = k as u16;
        n += v;
        below += bl;
        mismatch |= mm;
        b0 = b0.min(k);
        b1 = b1.max(b);
    }
    Pass {
        n: n as usize,
        below: below as usize,
        mismatch,
        b0: b0 as i32,
        b1,
    }
}

/// The rare strides above 4 (the same arithmetic, a stepping loop).
fn classify_dyn(row: &[f32], stride: usize, lo: i32, inv: f32, idx: &mut [u16]) -> Pass {
    let (mut n, mut below, mut mismatch, mut b0, mut b1) = (0u32, 0u32, 0u32, BINS as u32, -1i32);
    for (&z, d) in row.iter().step_by(stride).zip(idx.iter_mut()) {
        let (k, v, bl, mm, b) = classify_one(z, lo, inv);
        *d = k as u16;
        n += v;
        below += bl;
        mismatch |= mm;
        b0 = b0.min(k);
        b1 = b1.max(b);
    }
    Pass {
        n: n as usize,
        below: below as usize,
        mismatch,
        b0: b0 as i32,
        b1,
    }
}

#[inline(always)]
fn classify_portable(row: &[f32], stride: usize, lo: i32, inv: f32, idx: &mut [u16]) -> Pass {
    match stride {
        1 => classify_impl::<1>(row, lo, inv, idx),
        2 => classify_impl::<2>(row, lo, inv, idx),
        3 => classify_impl::<3>(row, lo, inv, idx),
        4 => classify_impl::<4>(row, lo, inv, idx),
        _ => classify_dyn(row, stride, lo, inv, idx),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn classify_avx2(row: &[f32], stride: usize, lo: i32, inv: f32, idx: &mut [u16]) -> Pass {
    classify_portable(row, stride, lo, inv, idx)
}

/// The classifying pass over every `stride`-th value of `row` (`idx` holds
/// `row.len().div_ceil(stride)` entries), compiled for AVX2 when the CPU has it (the
/// same integer and f32 operations, so the same result).
fn classify(row: &[f32], stride: usize, lo: i32, inv: f32, idx: &mut [u16]) -> Pass {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { classify_avx2(row, stride, lo, inv, idx) };
        }
    }
    classify_portable(row, stride, lo, inv, idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(v: &[f32]) -> Option<(f32, f32)> {
        let mut s: Vec<u32> = v.iter().map(|z| z.to_bits()).collect();
        select_stats(&mut s)
    }

    #[test]
    fn median_is_numpys() {
        let mut v: Vec<u32> = [3.0f32, 1.0, 2.0, 10.0]
            .iter()
            .map(|x| x.to_bits())
            .collect();
        assert_eq!(median_bits(&mut v), Some(2.5));
        let mut v: Vec<u32> = [3.0f32, 1.0, 2.0].iter().map(|x| x.to_bits()).collect();
        assert_eq!(median_bits(&mut v), Some(2.0));
        assert_eq!(median_bits(&mut []), None);
    }

    /// The counting path equals selection on quantised rows of every shape: narrow,
    /// wide, bimodal, with values outside the window, with and without a good hint.
    #[test]
    fn counting_equals_selection() {
        let inv = 1.0 / TUM_DEPTH_FACTOR as f32;
        let mut rs = RowStats::new(640);
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for case in 0..3000 {
            let n = 1 + (next() % 640) as usize;
            let centre = 1000 + (next() % 30000) as i32;
            let spread: i32 = [3, 40, 600, 5000, 20000][case % 5];
            let mut v: Vec<f32> = (0..n)
                .map(|i| {
                    let mut q = centre + (next() % (2 * spread + 1) as u32) as i32 - spread;
                    if case % 7 == 0 && i % 3 == 0 {
                        q = centre / 2; // a second mode: an object in the row
                    }
                    q.max(1) as f32 * inv
                })
                .collect();
            if case % 11 == 0 {
                v[0] = 1.23456; // not quantised: the whole row selects
            }
            let hint = match case % 3 {
                0 => None,
                1 => Some(centre as f32 * inv),
                _ => Some((centre + 3000) as f32 * inv),
            };
            let (got, m) = rs.stats(&v, 1, hint);
            assert_eq!(m, n);
            assert_eq!(got, reference(&v), "case {case}: n {n} spread {spread}");
        }
        assert_eq!(rs.stats(&[], 1, None), (None, 0));
        assert_eq!(rs.stats(&[0.0, f32::NAN], 1, None), (None, 0));
    }
}
