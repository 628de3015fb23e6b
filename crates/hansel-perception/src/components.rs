//! Connected components with statistics: OpenCV's
//! `connectedComponentsWithStats(mask, connectivity = 8)`, with its label order and stats.
//!
//! The labelling is run based: each row's runs of set pixels are united (union-find,
//! the smaller index as root) with the runs of the row above that they touch
//! 8-connectedly. OpenCV's default 8-connected algorithm (Spaghetti, a block-based
//! scan) creates its provisional labels one 2x2 block at a time, in raster order of the
//! blocks, and numbers the final labels in the order of those provisional labels. A
//! component's final label therefore follows the first 2x2 block (block rows of two
//! pixel rows, then block columns) that it touches, and that is the order used here.
//! The statistics are OpenCV's: area, bounding box (left, top, width, height) and the
//! centroid as the exact mean of the pixel coordinates. Label 0, the background, is
//! not reported.

use crate::error::{PerceptionError, Result};

/// An integer pixel rectangle, as OpenCV's `CC_STAT_LEFT/TOP/WIDTH/HEIGHT`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelRect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// One component's statistics; `label` is OpenCV's (1-based).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ComponentStats {
    pub label: u32,
    pub area_px: u32,
    pub bbox: PixelRect,
    /// Mean (x, y) of the component's pixels.
    pub centroid: [f64; 2],
}

#[derive(Clone, Copy, Debug)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32, // exclusive
}

#[derive(Clone, Copy, Debug)]
struct Acc {
    key: u64,
    area: u64,
    sx: u64,
    sy: u64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// Reusable labelling buffers; after the first frames of a given size, labelling
/// allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct ConnectedComponents {
    runs: Vec<Run>,
    parent: Vec<u32>,
    // Final label (1-based) of each run's root, indexed by run.
    run_label: Vec<u32>,
    acc: Vec<Acc>,
    order: Vec<u32>,
    stats: Vec<ComponentStats>,
    width: usize,
    height: usize,
}

/// The length of the leading run of zero bytes of `row`.
#[inline(always)]
pub(crate) fn zero_prefix(row: &[u8]) -> usize {
    let mut x = 0;
    for c in row.chunks_exact(8) {
        if u64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]) != 0 {
            break;
        }
        x += 8;
    }
    x + row[x..].iter().take_while(|&&m| m == 0).count()
}

/// The length of the leading run of non-zero bytes of `row` (whole words of 255 are
/// skipped at once; any other non-zero byte is found byte by byte).
#[inline(always)]
fn set_prefix(row: &[u8]) -> usize {
    let mut x = 0;
    for c in row.chunks_exact(8) {
        if u64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]) != u64::MAX {
            break;
        }
        x += 8;
    }
    x + row[x..].iter().take_while(|&&m| m != 0).count()
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize]; // path halving
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}

impl ConnectedComponents {
    /// Buffers reserved for `RUNS` runs and `BLOBS` components up front, so that a frame
    /// with more of them than any frame before does not reallocate in the steady state
    /// (about 260 kB; a mask with more runs still works and grows the buffers).
    pub fn new() -> ConnectedComponents {
        const RUNS: usize = 8192;
        const BLOBS: usize = 1024;
        ConnectedComponents {
            runs: Vec::with_capacity(RUNS),
            parent: Vec::with_capacity(RUNS),
            run_label: Vec::with_capacity(RUNS),
            acc: Vec::with_capacity(BLOBS),
            order: Vec::with_capacity(BLOBS),
            stats: Vec::with_capacity(BLOBS),
            ..ConnectedComponents::default()
        }
    }

    /// Labels a `width x height` mask (non-zero = set) and returns the components'
    /// statistics in OpenCV's label order (`stats()[k]` has label `k + 1`).
    pub fn label(&mut self, mask: &[u8], width: usize, height: usize) -> Result<&[ComponentStats]> {
        self.label_strided(mask, width, height, width)
    }

    /// As [`ConnectedComponents::label`] for a `width x height` window of a buffer whose
    /// rows are `stride` bytes apart (e.g. a column band of a wider mask).
    pub fn label_strided(
        &mut self,
        mask: &[u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<&[ComponentStats]> {
        if stride < width || (height > 0 && mask.len() < (height - 1) * stride + width) {
            return Err(PerceptionError::Buffer(format!(
                "components of {width} x {height} (stride {stride}) got {} bytes",
                mask.len()
            )));
        }
        self.width = width;
        self.height = height;
        self.runs.clear();
        self.parent.clear();
        self.stats.clear();
        let mut prev = 0..0usize;
        for y in 0..height {
            let row = &mask[y * stride..y * stride + width];
            let start = self.runs.len();
            let mut x = 0;
            while x < width {
                // Skip background eight bytes at a time, then byte by byte.
                x += zero_prefix(&row[x..]);
                if x == width {
                    break;
                }
                let x0 = x;
                x += set_prefix(&row[x..]);
                let id = self.runs.len() as u32;
                self.runs.push(Run {
                    y: y as u32,
                    x0: x0 as u32,
                    x1: x as u32,
                });
                self.parent.push(id);
            }
            // Unite with the runs above that touch (8-connected: overlap of the ranges
            // widened by one pixel).
            let cur = start..self.runs.len();
            let mut j = prev.start;
            for i in cur.clone() {
                let r = self.runs[i];
                while j < prev.end && self.runs[j].x1 < r.x0 {
                    j += 1;
                }
                let mut k = j;
                while k < prev.end && self.runs[k].x0 <= r.x1 {
                    union(&mut self.parent, i as u32, k as u32);
                    k += 1;
                }
            }
            prev = cur;
        }
        // Accumulate per root.
        let bw = width.div_ceil(2) as u64;
        self.acc.clear();
        self.run_label.clear();
        self.run_label.resize(self.runs.len(), 0);
        self.order.clear();
        for i in 0..self.runs.len() {
            let root = find(&mut self.parent, i as u32) as usize;
            if root == i {
                self.run_label[i] = self.acc.len() as u32;
                self.acc.push(Acc {
                    key: u64::MAX,
                    area: 0,
                    sx: 0,
                    sy: 0,
                    x0: u32::MAX,
                    y0: u32::MAX,
                    x1: 0,
                    y1: 0,
                });
            } else {
                // Roots have smaller indices, so theirs is already set.
                self.run_label[i] = self.run_label[root];
            }
            let r = self.runs[i];
            let a = &mut self.acc[self.run_label[i] as usize];
            let len = (r.x1 - r.x0) as u64;
            a.key = a.key.min((r.y as u64 >> 1) * bw + (r.x0 as u64 >> 1));
            a.area += len;
            a.sx += (r.x0 as u64 + r.x1 as u64 - 1) * len / 2;
            a.sy += r.y as u64 * len;
            a.x0 = a.x0.min(r.x0);
            a.x1 = a.x1.max(r.x1);
            a.y0 = a.y0.min(r.y);
            a.y1 = a.y1.max(r.y + 1);
        }
        // OpenCV's label order: by first 2x2 block.
        self.order.extend(0..self.acc.len() as u32);
        let acc = &self.acc;
        self.order.sort_unstable_by_key(|&c| acc[c as usize].key);
        // `order[rank] = component`; invert into the final labels.
        self.stats.resize(self.acc.len(), ComponentStats::default());
        for (rank, &c) in self.order.iter().enumerate() {
            let a = &self.acc[c as usize];
            self.stats[rank] = ComponentStats {
                label: rank as u32 + 1,
                area_px: a.area as u32,
                bbox: PixelRect {
                    x: a.x0,
                    y: a.y0,
                    width: a.x1 - a.x0,
                    height: a.y1 - a.y0,
                },
                centroid: [a.sx as f64 / a.area as f64, a.sy as f64 / a.area as f64],
            };
        }
        // Reuse `acc.key` as the component -> label map.
        for (rank, &c) in self.order.iter().enumerate() {
            self.acc[c as usize].key = rank as u64 + 1;
        }
        for l in self.run_label.iter_mut() {
            *l = self.acc[*l as usize].key as u32;
        }
        Ok(&self.stats)
    }

    /// The statistics of the last labelling.
    pub fn stats(&self) -> &[ComponentStats] {
        &self.stats
    }

    /// The largest component; the lowest label wins a tie (numpy's `argmax`).
    pub fn largest(&self) -> Option<&ComponentStats> {
        self.stats
            .iter()
            .fold(None, |best: Option<&ComponentStats>, s| match best {
                Some(b) if b.area_px >= s.area_px => Some(b),
                _ => Some(s),
            })
    }

    /// Calls `f(y, x0, x1)` for every run (`x0..x1` on row `y`) of component `label`.
    pub fn for_each_run(&self, label: u32, mut f: impl FnMut(usize, usize, usize)) {
        for (r, &l) in self.runs.iter().zip(&self.run_label) {
            if l == label {
                f(r.y as usize, r.x0 as usize, r.x1 as usize);
            }
        }
    }

    /// Writes OpenCV's label image of the last labelling (`width x height`, 0 = background).
    pub fn write_labels(&self, out: &mut [i32]) -> Result<()> {
        if out.len() != self.width * self.height {
            return Err(PerceptionError::Buffer(format!(
                "label image needs {} values, got {}",
                self.width * self.height,
                out.len()
            )));
        }
        out.iter_mut().for_each(|l| *l = 0);
        for (r, &l) in self.runs.iter().zip(&self.run_label) {
            let row = r.y as usize * self.width;
            out[row + r.x0 as usize..row + r.x1 as usize]
                .iter_mut()
                .for_each(|o| *o = l as i32);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_touch_joins_and_block_order_numbers() {
        #[rustfmt::skip]
        let m = [
            0, 0, 0, 0, 1, 1,
            0, 1, 0, 0, 0, 0,
            0, 0, 1, 0, 0, 0,
            0, 0, 0, 0, 0, 1,
        ];
        let mut cc = ConnectedComponents::new();
        let s = cc.label(&m, 6, 4).unwrap().to_vec();
        assert_eq!(s.len(), 3);
        // (1,1) is in block 0 of block row 0 and comes first although (4,0) is
        // earlier in pixel raster order; it joins (2,2) diagonally.
        assert_eq!(s[0].area_px, 2);
        assert_eq!(
            s[0].bbox,
            PixelRect {
                x: 1,
                y: 1,
                width: 2,
                height: 2
            }
        );
        assert_eq!(
            s[1].bbox,
            PixelRect {
                x: 4,
                y: 0,
                width: 2,
                height: 1
            }
        );
        assert_eq!(s[1].centroid, [4.5, 0.0]);
        assert_eq!(s[2].area_px, 1);
        let mut labels = vec![0; 24];
        cc.write_labels(&mut labels).unwrap();
        assert_eq!(labels[7], 1);
        assert_eq!(labels[4], 2);
        assert_eq!(cc.largest().unwrap().label, 1);
        assert!(cc.label(&m, 7, 4).is_err());
    }
}
