//! Brute-force Hamming matching with k = 2 nearest neighbours and Lowe's ratio test,
//! the paper's VO step (iii).
//!
//! As OpenCV's `BFMatcher(NORM_HAMMING).knnMatch(query = previous, train = current,
//! k = 2)` followed by `m0.distance < ratio * m1.distance`: for each query descriptor
//! the two smallest Hamming distances over all train descriptors (ties keep the lower
//! train index, as OpenCV's scan), and a match is kept only when the best is clearly
//! better than the second best (Lowe 2004, Eq. "ratio test"). A query with fewer than
//! two train descriptors gets no match.
//!
//! The distance is XOR + popcount on four 64-bit words. On x86-64 the scan is compiled a
//! second time with the `popcnt` instruction enabled and chosen at run time; the result
//! is the same either way.

use crate::features::orb::Descriptor;

/// A ratio-test match between query (previous frame) and train (current frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    pub query: u32,
    pub train: u32,
    pub distance: u32,
}

#[inline(always)]
fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    (a[0] ^ b[0]).count_ones()
        + (a[1] ^ b[1]).count_ones()
        + (a[2] ^ b[2]).count_ones()
        + (a[3] ^ b[3]).count_ones()
}

#[inline(always)]
fn scan(query: &[Descriptor], train: &[Descriptor], ratio: f32, out: &mut Vec<Match>) {
    for (qi, q) in query.iter().enumerate() {
        let (mut b1, mut b2, mut j1) = (u32::MAX, u32::MAX, 0usize);
        for (j, t) in train.iter().enumerate() {
            let d = hamming(q, t);
            if d < b1 {
                b2 = b1;
                b1 = d;
                j1 = j;
            } else if d < b2 {
                b2 = d;
            }
        }
        if b2 != u32::MAX && (b1 as f32) < ratio * b2 as f32 {
            out.push(Match {
                query: qi as u32,
                train: j1 as u32,
                distance: b1,
            });
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn scan_popcnt(
    query: &[Descriptor],
    train: &[Descriptor],
    ratio: f32,
    out: &mut Vec<Match>,
) {
    scan(query, train, ratio, out)
}

/// KNN (k = 2) brute-force matching with the ratio test; `out` is cleared first and
/// filled in query order.
pub fn match_ratio(query: &[Descriptor], train: &[Descriptor], ratio: f32, out: &mut Vec<Match>) {
    out.clear();
    if train.len() < 2 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("popcnt") {
            // SAFETY: the CPU supports popcnt (checked just above); the function only
            // reads its slices and pushes to `out`.
            unsafe { scan_popcnt(query, train, ratio, out) };
            return;
        }
    }
    scan(query, train, ratio, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hansel_core::rng::Rng;

    fn rand_desc(r: &mut Rng) -> Descriptor {
        [r.next_u64(), r.next_u64(), r.next_u64(), r.next_u64()]
    }

    #[test]
    fn finds_the_noisy_copies_and_rejects_ambiguous_ones() {
        let mut r = Rng::new(3);
        let train: Vec<Descriptor> = (0..200).map(|_| rand_desc(&mut r)).collect();
        // Queries: noisy copies of train[3 k] (10 flipped bits) ...
        let mut query: Vec<Descriptor> = (0..50)
            .map(|k| {
                let mut d = train[3 * k];
                for _ in 0..10 {
                    let b = r.below(256) as usize;
                    d[b >> 6] ^= 1 << (b & 63);
                }
                d
            })
            .collect();
        // ... plus one half train[0], half train[1]: ambiguous, rejected.
        let amb = [train[0][0], train[0][1], train[1][2], train[1][3]];
        query.push(amb);
        let mut m = vec![];
        match_ratio(&query, &train, 0.75, &mut m);
        assert_eq!(m.len(), 50, "{m:?}");
        for x in &m {
            assert_eq!(x.train, 3 * x.query);
            assert!(x.distance <= 10);
        }
        // The portable scan gives the same.
        let mut m2 = vec![];
        scan(&query, &train, 0.75, &mut m2);
        assert_eq!(m, m2);
        match_ratio(&query, &train[..1], 0.75, &mut m2);
        assert!(m2.is_empty());
    }
}
