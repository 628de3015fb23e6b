//! The floor model of the depth-gated line tracker: the per-row depth EMA g_r
//! (Eq. row_ema), the SVD plane fit, and the floor gate.
//!
//! * Row statistics: each row's median and MAD (raw, about that frame's median, not
//!   scaled by 1.4826) over its valid depths (every `row_stats_column_stride`-th column), as numpy's `median` (mean of the two
//!   middle values). A selection per row, not a sort.
//! * Eq. row_ema: `g_r = (1 - alpha_g) g_r + alpha_g D_r` with D_r the row median,
//!   initialised by the first frame that sees the row.
//! * Plane fit, every `plane_every_frames` frames (0, 3, 6, ...): the pixels with
//!   `|z - g_r| < tau` are back-projected, subsampled by a uniform stride to at most
//!   `plane_max_points`, and the plane's normal is the singular vector of the smallest
//!   singular value of the centred points (here the eigenvector of the smallest
//!   eigenvalue of their 3x3 scatter matrix: the same vector, cheaper). The normal
//!   points towards the camera, so the plane `n . X + d = 0` has `d > 0` equal to the
//!   camera's height above the floor. (The paper writes `n^T p = d`; same plane.)
//! * Floor gate: valid depth, `|n . X + d| < residual` and `|d z / d row| < gradient`,
//!   the gradient being numpy's `gradient(axis=0)` (central differences, one-sided at
//!   the first and last rows) with invalid depths read as 0, as the reference does.
//!
//! Rows without valid depth (the floor is nearer than the sensor's range, or the row
//! dropped out) are the documented fallback: g_r keeps its last value (or stays unknown,
//! so no plane candidate and no obstacle test use it), and a row whose valid fraction is
//! at most `blind_row_max_valid_fraction` is "depth-blind", where the floor gate passes
//! and colour alone decides: no depth evidence exists there either way.

use hansel_core::{is_valid_depth, Intrinsics};
use nalgebra::{Matrix3, SymmetricEigen};

use crate::error::{PerceptionError, Result};
use crate::params::{FloorGate, PerceptionParams};

/// The fitted floor plane `n . X + offset_m = 0` in the camera frame (x right, y down,
/// z forward), with `|n| = 1` and `offset_m > 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorPlane {
    pub normal: [f64; 3],
    pub offset_m: f64,
}

impl FloorPlane {
    /// The camera's height above the floor: the distance from the origin to the plane.
    pub fn camera_height_m(&self) -> f64 {
        self.offset_m
    }
    /// Signed distance of a camera-frame point from the plane (positive on the camera's side).
    pub fn residual_m(&self, p: [f64; 3]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] + self.offset_m
    }
}

#[inline(always)]
fn clean(z: f32) -> f32 {
    if is_valid_depth(z) {
        z
    } else {
        0.0
    }
}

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

/// The per-row floor model, the plane and the floor gate. All buffers are sized at
/// construction; [`FloorModel::update`] allocates nothing.
#[derive(Clone, Debug)]
pub struct FloorModel {
    width: usize,
    height: usize,
    xr: Vec<f32>,
    yr: Vec<f32>,
    g: Vec<f32>,
    row_median: Vec<f32>,
    row_mad: Vec<f32>,
    row_blind: Vec<bool>,
    plane: Option<FloorPlane>,
    // Per-pixel plane coefficient n . (xr, yr, 1) = col_coef[u] + row_coef[v].
    col_coef: Vec<f32>,
    row_coef: Vec<f32>,
    frames: u64,
    last_fit_points: u32,
    scratch: Vec<u32>,
    cand: Vec<u32>,
}

impl FloorModel {
    pub fn new(k: &Intrinsics) -> Result<FloorModel> {
        k.validate()?;
        let (w, h) = (k.width as usize, k.height as usize);
        Ok(FloorModel {
            width: w,
            height: h,
            xr: (0..w).map(|u| ((u as f64 - k.cx) / k.fx) as f32).collect(),
            yr: (0..h).map(|v| ((v as f64 - k.cy) / k.fy) as f32).collect(),
            g: vec![f32::NAN; h],
            row_median: vec![f32::NAN; h],
            row_mad: vec![f32::NAN; h],
            row_blind: vec![true; h],
            plane: None,
            col_coef: vec![0.0; w],
            row_coef: vec![0.0; h],
            frames: 0,
            last_fit_points: 0,
            scratch: Vec::with_capacity(w),
            cand: Vec::with_capacity(w * h),
        })
    }

    /// Forgets everything learnt (a new run).
    pub fn reset(&mut self) {
        self.g.iter_mut().for_each(|g| *g = f32::NAN);
        self.row_median.iter_mut().for_each(|g| *g = f32::NAN);
        self.row_mad.iter_mut().for_each(|g| *g = f32::NAN);
        self.row_blind.iter_mut().for_each(|b| *b = true);
        self.plane = None;
        self.frames = 0;
        self.last_fit_points = 0;
    }

    /// Frames seen so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// True once the warm-up is over: the last frame's index (from 0) is at least
    /// `floor_warmup_frames`, as the reference counts.
    pub fn ready(&self, p: &PerceptionParams) -> bool {
        self.frames > p.floor_warmup_frames as u64
    }

    /// g_r in metres, `None` while the row has never had valid depth.
    pub fn row_depth_m(&self, r: usize) -> Option<f32> {
        self.g.get(r).copied().filter(|g| g.is_finite())
    }

    /// The last frame's MAD of row r in metres, `None` if the row had no valid depth.
    pub fn row_mad_m(&self, r: usize) -> Option<f32> {
        self.row_mad.get(r).copied().filter(|g| g.is_finite())
    }

    /// The last frame's median of row r in metres.
    pub fn row_median_m(&self, r: usize) -> Option<f32> {
        self.row_median.get(r).copied().filter(|g| g.is_finite())
    }

    /// True when row r was depth-blind in the last frame.
    pub fn row_blind(&self, r: usize) -> bool {
        self.row_blind.get(r).copied().unwrap_or(true)
    }

    pub fn plane(&self) -> Option<FloorPlane> {
        self.plane
    }

    /// Points used by the last successful plane fit.
    pub fn last_fit_points(&self) -> u32 {
        self.last_fit_points
    }

    /// One frame: row statistics, Eq. row_ema, and the plane fit when it is due. A frame
    /// without any valid depth is refused ([`PerceptionError::NoValidDepth`]).
    /// `depth_m` is the frame's z-depth (row-major, invalid as in `is_valid_depth`).
    pub fn update(&mut self, depth_m: &[f32], p: &PerceptionParams) -> Result<()> {
        let (w, h) = (self.width, self.height);
        if depth_m.len() != w * h {
            return Err(PerceptionError::Buffer(format!(
                "depth has {} values, the floor model needs {}",
                depth_m.len(),
                w * h
            )));
        }
        if !depth_m.iter().any(|z| is_valid_depth(*z)) {
            return Err(PerceptionError::NoValidDepth);
        }
        let stride = p.row_stats_column_stride as usize;
        let blind_max = (p.blind_row_max_valid_fraction * w.div_ceil(stride) as f32) as usize;
        for r in 0..h {
            let row = &depth_m[r * w..(r + 1) * w];
            self.scratch.clear();
            self.scratch.extend(
                row.iter()
                    .step_by(stride)
                    .filter(|z| is_valid_depth(**z))
                    .map(|z| z.to_bits()),
            );
            let n = self.scratch.len();
            self.row_blind[r] = n <= blind_max;
            let Some(med) = median_bits(&mut self.scratch) else {
                // No valid depth: keep g_r as it is (the documented fallback).
                self.row_median[r] = f32::NAN;
                self.row_mad[r] = f32::NAN;
                continue;
            };
            for v in self.scratch.iter_mut() {
                *v = (f32::from_bits(*v) - med).abs().to_bits();
            }
            let mad = median_bits(&mut self.scratch).unwrap_or(0.0);
            self.row_median[r] = med;
            self.row_mad[r] = mad;
            // Eq. row_ema
            let g = &mut self.g[r];
            *g = if g.is_finite() {
                (1.0 - p.floor_alpha) * *g + p.floor_alpha * med
            } else {
                med
            };
        }
        if self.frames % p.plane_every_frames as u64 == 0 {
            self.fit_plane(depth_m, p);
        }
        self.frames += 1;
        Ok(())
    }

    fn fit_plane(&mut self, depth_m: &[f32], p: &PerceptionParams) {
        let w = self.width;
        self.cand.clear();
        for (r, &g) in self.g.iter().enumerate() {
            if !g.is_finite() {
                continue;
            }
            let row = &depth_m[r * w..(r + 1) * w];
            for (u, &z) in row.iter().enumerate() {
                if is_valid_depth(z) && (z - g).abs() < p.plane_tau_m {
                    self.cand.push((r * w + u) as u32);
                }
            }
        }
        let n = self.cand.len();
        if n < p.plane_min_points as usize {
            return;
        }
        let max = p.plane_max_points as usize;
        let stride = n.div_ceil(max);
        let point = |i: u32| {
            let (r, u) = (i as usize / w, i as usize % w);
            let z = depth_m[i as usize] as f64;
            [self.xr[u] as f64 * z, self.yr[r] as f64 * z, z]
        };
        let mut c = [0.0f64; 3];
        let mut m = 0usize;
        for &i in self.cand.iter().step_by(stride) {
            let x = point(i);
            (0..3).for_each(|k| c[k] += x[k]);
            m += 1;
        }
        (0..3).for_each(|k| c[k] /= m as f64);
        let mut s = Matrix3::<f64>::zeros();
        for &i in self.cand.iter().step_by(stride) {
            let x = point(i);
            let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
            for a in 0..3 {
                for b in a..3 {
                    s[(a, b)] += d[a] * d[b];
                }
            }
        }
        for a in 0..3 {
            for b in 0..a {
                s[(a, b)] = s[(b, a)];
            }
        }
        let eig = SymmetricEigen::new(s);
        let k = eig.eigenvalues.imin();
        let nv = eig.eigenvectors.column(k);
        let norm = nv.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return;
        }
        let mut nrm = [nv[0] / norm, nv[1] / norm, nv[2] / norm];
        let mut d = -(nrm[0] * c[0] + nrm[1] * c[1] + nrm[2] * c[2]);
        if !d.is_finite() {
            return;
        }
        if d < 0.0 {
            // Orient the normal towards the camera: the camera is on the + side.
            nrm = [-nrm[0], -nrm[1], -nrm[2]];
            d = -d;
        }
        self.plane = Some(FloorPlane {
            normal: nrm,
            offset_m: d,
        });
        let nf = [nrm[0] as f32, nrm[1] as f32, nrm[2] as f32];
        for (cc, &x) in self.col_coef.iter_mut().zip(&self.xr) {
            *cc = nf[0] * x;
        }
        for (rc, &y) in self.row_coef.iter_mut().zip(&self.yr) {
            *rc = nf[1] * y + nf[2];
        }
        self.last_fit_points = m as u32;
    }

    /// |d z / d row| at pixel (u, v) as numpy's `gradient(axis=0)`, invalid read as 0.
    #[inline]
    pub fn vertical_gradient(&self, depth_m: &[f32], u: usize, v: usize) -> f32 {
        let (w, h) = (self.width, self.height);
        if h < 2 {
            return 0.0;
        }
        let at = |r: usize| clean(depth_m[r * w + u]);
        if v == 0 {
            at(1) - at(0)
        } else if v == h - 1 {
            at(h - 1) - at(h - 2)
        } else {
            0.5 * (at(v + 1) - at(v - 1))
        }
    }

    /// The floor gate at pixel (u, v) (both in range; `depth_m` of the model's size).
    /// False while no plane has been fitted, except on depth-blind rows, where it passes.
    #[inline]
    pub fn is_floor(&self, depth_m: &[f32], u: usize, v: usize, gate: FloorGate) -> bool {
        if self.row_blind[v] {
            return true;
        }
        let Some(plane) = self.plane else {
            return false;
        };
        let z = depth_m[v * self.width + u];
        if !is_valid_depth(z) {
            return false;
        }
        let resid = z * (self.col_coef[u] + self.row_coef[v]) + plane.offset_m as f32;
        resid.abs() < gate.residual_m
            && (gate.gradient_max_m_per_row == f32::INFINITY
                || self.vertical_gradient(depth_m, u, v).abs() < gate.gradient_max_m_per_row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// A synthetic flat floor seen by the paper's camera: the fitted plane gives the
    /// camera height and the normal, and rows beyond the horizon stay unknown.
    #[test]
    fn plane_fit_recovers_a_synthetic_floor() {
        let k = Intrinsics::paper();
        let (pitch, hgt) = (25f64.to_radians(), 0.2);
        let mut depth = vec![0.0f32; 640 * 480];
        for v in 0..480 {
            let below = pitch + ((v as f64 - 240.0) / 617.0).atan();
            if below <= 0.01 {
                continue;
            }
            let z = hgt / below.sin() * (below - pitch).cos();
            for u in 0..640 {
                depth[v * 640 + u] = z as f32;
            }
        }
        let mut f = FloorModel::new(&k).unwrap();
        let p = PerceptionParams::default();
        f.update(&depth, &p).unwrap();
        let plane = f.plane().unwrap();
        assert!((plane.camera_height_m() - 0.2).abs() < 1e-4, "{plane:?}");
        // The floor normal in the camera frame points up-and-back: (0, -cos, -sin)(pitch).
        assert!((plane.normal[1] + pitch.cos()).abs() < 1e-3, "{plane:?}");
        assert!(f.row_depth_m(0).is_some() && !f.row_blind(0));
        assert!(f.is_floor(&depth, 320, 400, p.floor_gate_for(Default::default())));
    }
}
