//! The floor model of the depth-gated line tracker: the per-row depth EMA g_r
//! (Eq. row_ema), the SVD plane fit, and the floor gate.
//!
//! * Row statistics: each row's median and MAD (raw, about that frame's median, not
//!   scaled by 1.4826) over its valid depths (every `row_stats_column_stride`-th
//!   column), as numpy's `median` (mean of the two middle values), counted in a
//!   histogram of the quantised depth (module `row_stats`).
//! * Eq. row_ema: `g_r = (1 - alpha_g) g_r + alpha_g D_r` with D_r the row median,
//!   initialised by the first frame that sees the row.
//! * Plane fit, every `plane_every_frames` frames (0, 3, 6, ...): the pixels with
//!   `|z - g_r| < tau` (and, once a plane exists, within tau of it), on every 2nd row
//!   and column, are back-projected, subsampled by a uniform stride to at most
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

use hansel_core::{is_valid_depth, CameraMount, Intrinsics};
use nalgebra::{Matrix3, SymmetricEigen};

use crate::components::zero_prefix;
use crate::error::{PerceptionError, Result};
use crate::params::{FloorGate, PerceptionParams};
use crate::row_stats::RowStats;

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
    /// The floor as the camera `mount` sees it when the robot stands on it level:
    /// world up in camera axes, at the mount's height.
    pub fn of_mount(mount: &CameraMount) -> FloorPlane {
        let up = mount.rotation(0.0).transpose() * nalgebra::Vector3::z();
        FloorPlane {
            normal: [up[0], up[1], up[2]],
            offset_m: mount.height_m,
        }
    }
    /// Angle between this plane's normal and `other`'s, degrees.
    pub fn tilt_from_deg(&self, other: &FloorPlane) -> f64 {
        let c: f64 = (0..3).map(|k| self.normal[k] * other.normal[k]).sum();
        c.clamp(-1.0, 1.0).acos().to_degrees()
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
    /// The mount's plane (`floor_prior_max_tilt_deg`), if a prior is used.
    prior: Option<FloorPlane>,
    // Per-pixel plane coefficient n . (xr, yr, 1) = col_coef[u] + row_coef[v].
    col_coef: Vec<f32>,
    row_coef: Vec<f32>,
    frames: u64,
    last_fit_points: u32,
    stats: RowStats,
    /// Plane-fit candidates, `row << 16 | column`.
    cand: Vec<u32>,
}

impl FloorModel {
    pub fn new(k: &Intrinsics) -> Result<FloorModel> {
        k.validate()?;
        let (w, h) = (k.width as usize, k.height as usize);
        if w > 0xFFFF || h > 0xFFFF {
            return Err(PerceptionError::Buffer(format!(
                "{w} x {h}: the floor model takes images up to 65535 pixels a side"
            )));
        }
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
            prior: None,
            col_coef: vec![0.0; w],
            row_coef: vec![0.0; h],
            frames: 0,
            last_fit_points: 0,
            stats: RowStats::new(w),
            cand: Vec::with_capacity(w * h),
        })
    }

    /// Takes `prior` as the plane the fit starts from and may not stray from
    /// (`floor_prior_max_tilt_deg`); `None` = the paper's unconstrained fit.
    pub fn set_prior(&mut self, prior: Option<FloorPlane>) {
        self.prior = prior;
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
            // Last frame's median, else g_r, centres the counting window.
            let hint = Some(self.row_median[r])
                .filter(|m| m.is_finite())
                .or(Some(self.g[r]).filter(|g| g.is_finite()));
            let (stats, n) = self.stats.stats(row, stride, hint);
            self.row_blind[r] = n <= blind_max;
            let Some((med, mad)) = stats else {
                // No valid depth: keep g_r as it is (the documented fallback).
                self.row_median[r] = f32::NAN;
                self.row_mad[r] = f32::NAN;
                continue;
            };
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
        let tau = p.plane_tau_m;
        // The previous plane, else the prior: the first fit's candidates are then
        // floor by the mount's geometry, not whatever fills most of a row.
        let prev = match (self.plane, self.prior) {
            (Some(pl), _) => Some(pl.offset_m as f32),
            (None, Some(pr)) => {
                self.set_coefficients(&pr);
                Some(pr.offset_m as f32)
            }
            (None, None) => None,
        };
        let by_plane_only = self.prior.is_some();
        // Candidates on every 2nd row and column: a quarter of the image still holds
        // some 70 000 floor pixels, which the stride below thins to plane_max_points.
        for (r, &g) in self.g.iter().enumerate().step_by(2) {
            if !g.is_finite() {
                continue;
            }
            let row = &depth_m[r * w..(r + 1) * w];
            let rc = self.row_coef[r];
            for (u, &z) in row.iter().enumerate().step_by(2) {
                // Within tau of the row model, and (once there is a plane) within tau of
                // it too: a wall or a box that fills most of a row moves that row's
                // median onto itself, and only the plane tells its pixels from floor.
                // With the mount's prior the plane alone decides: the row model of
                // such a row would refuse the floor beside the box.
                if is_valid_depth(z)
                    && (by_plane_only || (z - g).abs() < tau)
                    && prev.is_none_or(|d| (z * (self.col_coef[u] + rc) + d).abs() < tau)
                {
                    // Row and column packed (no division to unpack them).
                    self.cand.push(((r as u32) << 16) | u as u32);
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
            let (r, u) = ((i >> 16) as usize, (i & 0xFFFF) as usize);
            let z = depth_m[r * w + u] as f64;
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
        let plane = FloorPlane {
            normal: nrm,
            offset_m: d,
        };
        if let Some(pr) = self.prior {
            if plane.tilt_from_deg(&pr) > p.floor_prior_max_tilt_deg
                || (plane.offset_m - pr.offset_m).abs() > p.floor_prior_max_height_m
            {
                // Refused: the coefficients go back to the plane kept (the prior's
                // were set above when there was none).
                if let Some(kept) = self.plane {
                    self.set_coefficients(&kept);
                }
                return;
            }
        }
        self.plane = Some(plane);
        self.set_coefficients(&plane);
        self.last_fit_points = m as u32;
    }

    /// The per-pixel coefficients of `plane` (`plane_row`).
    fn set_coefficients(&mut self, plane: &FloorPlane) {
        let nf = plane.normal.map(|v| v as f32);
        for (cc, &x) in self.col_coef.iter_mut().zip(&self.xr) {
            *cc = nf[0] * x;
        }
        for (rc, &y) in self.row_coef.iter_mut().zip(&self.yr) {
            *rc = nf[1] * y + nf[2];
        }
    }

    /// The fitted plane as per-pixel coefficients: `(col, row, offset)` with the plane's
    /// value at a pixel of depth z being `z * (col[u] + row) + offset` (its height above
    /// the floor, metres), `None` before the first fit or for a row out of range.
    #[inline]
    pub fn plane_row(&self, v: usize) -> Option<(&[f32], f32, f32)> {
        let plane = self.plane?;
        let rc = *self.row_coef.get(v)?;
        Some((&self.col_coef, rc, plane.offset_m as f32))
    }

    /// |d z / d row| at pixel (u, v) as numpy's `gradient(axis=0)`, invalid read as 0.
    #[inline(always)]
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

    /// The far field's floor gate at pixel (u, v): the plane residual below
    /// `residual_m`, and the vertical depth gradient within half of the floor's own.
    /// Far away the floor's depth grows fast from row to row (0.05 m per row at 2.5 m)
    /// while a vertical face's stays put, so the gradient tells the bottom strip of a
    /// desk or a box, which no residual tolerance can, from floor. (The gradient noise,
    /// sigma 1.06 mm z^2, is 13 % of the floor's gradient at every distance.) Passes on
    /// depth-blind rows; false without a plane or where a neighbouring row's ray does
    /// not meet the floor.
    pub fn is_far_floor(&self, depth_m: &[f32], u: usize, v: usize, residual_m: f32) -> bool {
        if self.row_blind[v] {
            return true;
        }
        let (w, h) = (self.width, self.height);
        let Some(plane) = self.plane else {
            return false;
        };
        let z = depth_m[v * w + u];
        if h < 2 || !is_valid_depth(z) {
            return false;
        }
        let off = plane.offset_m as f32;
        if (z * (self.col_coef[u] + self.row_coef[v]) + off).abs() >= residual_m {
            return false;
        }
        let floor_z = |r: usize| {
            let c = self.col_coef[u] + self.row_coef[r];
            (c < 0.0).then(|| -off / c)
        };
        let (a, b, scale) = if v == 0 {
            (0, 1, 1.0)
        } else if v == h - 1 {
            (h - 2, h - 1, 1.0)
        } else {
            (v - 1, v + 1, 0.5)
        };
        let (Some(za), Some(zb)) = (floor_z(a), floor_z(b)) else {
            return false;
        };
        let expected = scale * (zb - za);
        (self.vertical_gradient(depth_m, u, v) - expected).abs() <= 0.5 * expected.abs()
    }

    /// [`FloorModel::is_floor`] on row `v` where `color` (that row's colour mask) is
    /// set: `out[u]` is 255 where both hold, else 0. Skips unset stretches a word at a
    /// time; identical to calling `is_floor` per set pixel.
    pub(crate) fn gate_row(
        &self,
        depth_m: &[f32],
        v: usize,
        gate: FloorGate,
        color: &[u8],
        out: &mut [u8],
    ) {
        if self.row_blind[v] {
            for (o, &c) in out.iter_mut().zip(color) {
                *o = if c != 0 { 255 } else { 0 };
            }
            return;
        }
        out.fill(0);
        let Some(plane) = self.plane else {
            return;
        };
        let (w, off, rc) = (self.width, plane.offset_m as f32, self.row_coef[v]);
        let row = &depth_m[v * w..(v + 1) * w];
        let color = &color[..w.min(color.len())];
        let mut u = 0;
        while u < color.len() {
            u += zero_prefix(&color[u..]);
            // The stretch of set pixels from u.
            while u < color.len() && color[u] != 0 {
                let z = row[u];
                if is_valid_depth(z) {
                    let resid = z * (self.col_coef[u] + rc) + off;
                    if resid.abs() < gate.residual_m
                        && (gate.gradient_max_m_per_row == f32::INFINITY
                            || self.vertical_gradient(depth_m, u, v).abs()
                                < gate.gradient_max_m_per_row)
                    {
                        out[u] = 255;
                    }
                }
                u += 1;
            }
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

    /// The protocol camera's view of a flat floor: z-depth per row (0 above the horizon).
    fn floor_depth() -> Vec<f32> {
        let (pitch, hgt) = (25f64.to_radians(), 0.2);
        let mut depth = vec![0.0f32; 640 * 480];
        for v in 0..480 {
            let below = pitch + ((v as f64 - 240.0) / 617.0).atan();
            if below <= 0.01 {
                continue;
            }
            let z = hgt / below.sin() * (below - pitch).cos();
            depth[v * 640..(v + 1) * 640].fill(z as f32);
        }
        depth
    }

    /// A start facing a box that fills the right three fifths of the view from 0.35 m:
    /// its face holds most of every row it reaches, so the row medians are its depth.
    /// The unconstrained fit tilts onto it; with the mount's plane as prior the fit is
    /// the floor's, and the gate passes the floor beside the box and refuses the face.
    #[test]
    fn the_mount_prior_keeps_the_plane_on_the_floor_beside_a_near_box() {
        let k = Intrinsics::paper();
        let mut depth = floor_depth();
        for v in 0..480 {
            for u in 256..640 {
                let z = &mut depth[v * 640 + u];
                if *z == 0.0 || *z > 0.35 {
                    *z = 0.35;
                }
            }
        }
        let mount = FloorPlane::of_mount(&CameraMount::protocol());
        let fit = |prior: bool| {
            let mut p = PerceptionParams::default();
            if prior {
                p.floor_prior_max_tilt_deg = 10.0;
            }
            let mut f = FloorModel::new(&k).unwrap();
            f.set_prior(prior.then_some(mount));
            for _ in 0..7 {
                f.update(&depth, &p).unwrap();
            }
            (f, p)
        };
        let (free, _) = fit(false);
        let tilt = free.plane().unwrap().tilt_from_deg(&mount);
        assert!(
            tilt > 10.0,
            "the unconstrained fit stays on the floor ({tilt} deg)"
        );
        let (f, p) = fit(true);
        let plane = f.plane().unwrap();
        assert!(plane.tilt_from_deg(&mount) < 1.5, "{plane:?}");
        assert!((plane.camera_height_m() - 0.2).abs() < 0.005, "{plane:?}");
        let gate = p.floor_gate_for(Default::default());
        assert!(f.is_floor(&depth, 100, 300, gate), "floor beside the box");
        assert!(!f.is_floor(&depth, 400, 240, gate), "the box's face");
    }

    /// A synthetic flat floor seen by the paper's camera: the fitted plane gives the
    /// camera height and the normal, and rows beyond the horizon stay unknown.
    #[test]
    fn plane_fit_recovers_a_synthetic_floor() {
        let k = Intrinsics::paper();
        let pitch = 25f64.to_radians();
        let depth = floor_depth();
        let mut f = FloorModel::new(&k).unwrap();
        let p = PerceptionParams::default();
        f.update(&depth, &p).unwrap();
        let plane = f.plane().unwrap();
        assert!(plane.tilt_from_deg(&FloorPlane::of_mount(&CameraMount::protocol())) < 0.01);
        assert!((plane.camera_height_m() - 0.2).abs() < 1e-4, "{plane:?}");
        // The floor normal in the camera frame points up-and-back: (0, -cos, -sin)(pitch).
        assert!((plane.normal[1] + pitch.cos()).abs() < 1e-3, "{plane:?}");
        assert!(f.row_depth_m(0).is_some() && !f.row_blind(0));
        assert!(f.is_floor(&depth, 320, 400, p.floor_gate_for(Default::default())));
    }
}
