//! `medBlur` of Eq. mask: OpenCV's `medianBlur(mask, ksize)` on a binary 8-bit mask.
//!
//! On a mask of 0 and 255 the median of a k x k window is 255 exactly when more than
//! half of its k^2 pixels are set, so the median is a majority count: a vertical sum
//! of k rows per column, then a horizontal sum of k columns. OpenCV's `medianBlur`
//! replicates the border (`BORDER_REPLICATE`), and so does this: out-of-image rows and
//! columns read the nearest edge pixel. Any non-zero input counts as set.

use crate::error::{PerceptionError, Result};

/// Reusable column-count buffers for [`MedianBlur::apply`].
#[derive(Clone, Debug, Default)]
pub struct MedianBlur {
    cols: Vec<u8>,
    padded: Vec<u8>,
}

impl MedianBlur {
    pub fn new() -> MedianBlur {
        MedianBlur::default()
    }

    /// `dst = medianBlur(src, ksize)` for `width x height` binary masks (255 / 0 out).
    /// `ksize` must be odd and at most 15 (so that k^2 counts fit a byte).
    pub fn apply(
        &mut self,
        src: &[u8],
        dst: &mut [u8],
        width: usize,
        height: usize,
        ksize: usize,
    ) -> Result<()> {
        let n = width * height;
        if src.len() != n || dst.len() != n {
            return Err(PerceptionError::Buffer(format!(
                "median blur of {width} x {height} got {} and {} bytes",
                src.len(),
                dst.len()
            )));
        }
        if ksize % 2 == 0 || ksize > 15 {
            return Err(PerceptionError::Param {
                name: "median_ksize",
                why: format!("{ksize} must be odd and at most 15"),
            });
        }
        if n == 0 {
            return Ok(());
        }
        let r = ksize / 2;
        let majority = (ksize * ksize / 2) as u8; // set when count > majority
        self.cols.clear();
        self.cols.resize(width, 0);
        self.padded.clear();
        self.padded.resize(width + 2 * r, 0);
        // The column counts of the k rows around y, slid down one row at a time: row
        // clamp(y - 1 - r) leaves the window and row clamp(y + r) enters it. Every
        // loop below is a plain byte loop that vectorises.
        for dy in 0..ksize {
            let yy = dy.saturating_sub(r).min(height - 1);
            let row = &src[yy * width..(yy + 1) * width];
            for (c, &m) in self.cols.iter_mut().zip(row) {
                *c += (m != 0) as u8;
            }
        }
        for y in 0..height {
            if y > 0 {
                let (yo, yi) = ((y - 1).saturating_sub(r), (y + r).min(height - 1));
                let (out, inn) = (
                    &src[yo * width..(yo + 1) * width],
                    &src[yi * width..(yi + 1) * width],
                );
                for ((c, &o), &i) in self.cols.iter_mut().zip(out).zip(inn) {
                    *c = c.wrapping_add((i != 0) as u8).wrapping_sub((o != 0) as u8);
                }
            }
            let (first, last) = (self.cols[0], self.cols[width - 1]);
            self.padded[..r].iter_mut().for_each(|p| *p = first);
            self.padded[r..r + width].copy_from_slice(&self.cols);
            self.padded[r + width..].iter_mut().for_each(|p| *p = last);
            // The k-wide horizontal sums, accumulated in the output row.
            let out = &mut dst[y * width..(y + 1) * width];
            out.copy_from_slice(&self.padded[..width]);
            for dx in 1..ksize {
                for (o, &p) in out.iter_mut().zip(&self.padded[dx..dx + width]) {
                    *o += p;
                }
            }
            for o in out.iter_mut() {
                *o = if *o > majority { 255 } else { 0 };
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_specks_keeps_blocks_and_replicates_borders() {
        let (w, h) = (12, 10);
        let mut src = vec![0u8; w * h];
        src[5 * w + 5] = 255; // an isolated speck
        for y in 0..4 {
            for x in 0..4 {
                src[y * w + x] = 255; // a corner block: replicate keeps its corner
            }
        }
        let mut dst = vec![7u8; w * h];
        MedianBlur::new().apply(&src, &mut dst, w, h, 5).unwrap();
        assert_eq!(dst[5 * w + 5], 0);
        assert_eq!(dst[0], 255);
        assert_eq!(dst[w + 1], 255);
        assert!(dst.iter().all(|&d| d == 0 || d == 255));
        assert!(MedianBlur::new().apply(&src, &mut dst, w, h, 4).is_err());
        assert!(MedianBlur::new()
            .apply(&src, &mut dst[1..], w, h, 5)
            .is_err());
    }
}
