//! The depth-gated line tracker: Eq. ema (hue model), Eq. row_ema (floor model) and
//! Eq. mask, `M_near = medBlur(M_color AND M_floor)` (with `remove_object_feet`, less
//! the feet of objects of the line's hue, `object_foot`), on the bottom half of the frame,
//! then the largest 8-connected blob; when that blob is under `near_min_area_px` the
//! relaxed far-field mask (a fixed hue band, top half, with the far floor gate of
//! [`FloorModel::is_far_floor`]) takes over, and a
//! far blob under `far_min_area_px` means the line is lost.
//!
//! The three stages are separately callable, in order, on the same frame, so that a
//! benchmark can time them: [`LineTracker::hsv_masks`], [`LineTracker::floor_stage`],
//! [`LineTracker::components`]. [`LineTracker::process`] runs all three. The
//! controller passes a [`TrackerMode`] per frame: in recovery h* is frozen and the
//! relaxations of Algorithm "recovery" apply; the confirmation test (near blob area
//! and centroid row) is reported on every frame.

use hansel_core::{CameraMount, Intrinsics, RgbdFrame};

use crate::acquisition::LineSearch;
use crate::components::{ComponentStats, ConnectedComponents, PixelRect};
use crate::error::{PerceptionError, Result};
use crate::floor_line::{
    fit_floor_line, line_angle_deg, line_width_on_floor, run_centre_on_floor, FloorPoints,
    NearLine, FIT_ROW_STEP,
};
use crate::floor_model::{FloorModel, FloorPlane};
use crate::hsv::{rgb_to_hsv_pixel, ColorMask, HueBand};
use crate::hue_model::{circular_median, HueModel};
use crate::median_blur::MedianBlur;
use crate::object_foot::{FootFilter, GAP_ROWS};
use crate::params::{HueSeed, PerceptionParams, TrackerMode};

/// The width estimate learns only from blobs within this of the heading, degrees.
pub const WIDTH_MAX_ANGLE_DEG: f64 = 20.0;
/// Widths measured outside these are not a painted line's (a blob merged with another),
/// metres.
pub const MIN_LINE_WIDTH_M: f64 = 0.01;
pub const MAX_LINE_WIDTH_M: f64 = 0.15;

/// Which mask the line was found in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSource {
    Near,
    Far,
    Lost,
}

/// The largest blob of a mask, in full-frame pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlobStats {
    pub area_px: u32,
    pub centroid_px: [f64; 2],
    pub bbox: PixelRect,
}

impl BlobStats {
    fn from_component(s: &ComponentStats, row_offset: u32) -> BlobStats {
        BlobStats {
            area_px: s.area_px,
            centroid_px: [s.centroid[0], s.centroid[1] + row_offset as f64],
            bbox: PixelRect {
                y: s.bbox.y + row_offset,
                ..s.bbox
            },
        }
    }
}

/// The recovery confirmation test of Algorithm "recovery", on this frame's near blob.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Confirmation {
    /// (a) near blob area >= `confirm_min_area_px`.
    pub area_ok: bool,
    /// (b) near blob centroid row > `confirm_centroid_below_frac * height`.
    pub centroid_low: bool,
}

impl Confirmation {
    pub fn confirmed(&self) -> bool {
        self.area_ok && self.centroid_low
    }
}

/// What the line tracker saw in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineObservation {
    /// Index of the frame since the tracker was built or reset (0-based).
    pub frame_index: u64,
    pub mode: TrackerMode,
    pub source: LineSource,
    /// Largest blob of M_near (rows h/2..h), if any.
    pub near: Option<BlobStats>,
    /// That blob's line on the floor (`floor_line`), when there is a near blob.
    pub near_line: Option<NearLine>,
    /// Largest blob of the far-field mask (rows 0..h/2), when the far field ran.
    pub far: Option<BlobStats>,
    /// h* after this frame's update (OpenCV hue units).
    pub hue_ref: Option<f32>,
    /// The near colour band used on this frame.
    pub hue_band: Option<HueBand>,
    pub confirmation: Confirmation,
    pub plane: Option<FloorPlane>,
    /// True once the floor model's warm-up is over (obstacles are reported).
    pub floor_ready: bool,
    pub width: u32,
}

impl LineObservation {
    /// The blob the controller follows: near if the near field holds the line, else far.
    pub fn followed(&self) -> Option<&BlobStats> {
        match self.source {
            LineSource::Near => self.near.as_ref(),
            LineSource::Far => self.far.as_ref(),
            LineSource::Lost => None,
        }
    }

    pub fn visible(&self) -> bool {
        self.source != LineSource::Lost
    }

    /// e_k of Eq. pid: `(c_x - w/2) / (w/2)` of the followed blob.
    pub fn lateral_error(&self) -> Option<f64> {
        let half = self.width as f64 / 2.0;
        self.followed().map(|b| (b.centroid_px[0] - half) / half)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Idle,
    Colour,
    Floor,
}

/// The depth-gated line tracker. Owns every buffer it needs; after construction a frame
/// allocates nothing.
#[derive(Clone, Debug)]
pub struct LineTracker {
    params: PerceptionParams,
    k: Intrinsics,
    mount: CameraMount,
    width: usize,
    height: usize,
    half: usize,
    hue: HueModel,
    floor: FloorModel,
    color: Vec<u8>,
    gated: Vec<u8>,
    near: Vec<u8>,
    far: Vec<u8>,
    blur: MedianBlur,
    cc: ConnectedComponents,
    /// `remove_object_feet`: the pass over the gated mask (`object_foot`).
    feet: FootFilter,
    /// The colour and gated masks of one row above the near half (the feet's pass
    /// starts above it: an object straddling the half's top row stands there).
    above: [Vec<u8>; 2],
    /// The line's width on the floor in force (`line_width_m`, or with
    /// `learn_line_width` its estimate), metres.
    line_width_m: f64,
    /// The line search of `hue_seed = line_blob` (none in the paper's mode).
    search: Option<LineSearch>,
    band: Option<HueBand>,
    stage: Stage,
    mode: TrackerMode,
    frame_index: u64,
}

impl LineTracker {
    /// A tracker for camera `k` on `mount`; `params` are stated for the reference
    /// camera and carried over to `k` ([`PerceptionParams::for_camera`]).
    pub fn new(
        params: PerceptionParams,
        k: &Intrinsics,
        mount: &CameraMount,
    ) -> Result<LineTracker> {
        params.validate()?;
        k.validate()?;
        mount.validate().map_err(|e| PerceptionError::Param {
            name: "mount",
            why: e.to_string(),
        })?;
        let params = params.for_camera(k);
        let line_search = (params.hue_seed == HueSeed::LineBlob).then(|| LineSearch::new(k));
        let (w, h) = (k.width as usize, k.height as usize);
        let half = h / 2;
        let line_width_m = params.line_width_m;
        let mut floor = FloorModel::new(k)?;
        floor.set_prior(
            (params.floor_prior_max_tilt_deg > 0.0).then(|| FloorPlane::of_mount(mount)),
        );
        Ok(LineTracker {
            floor,
            params,
            k: *k,
            mount: *mount,
            width: w,
            height: h,
            half,
            hue: HueModel::new(),
            color: vec![0; w * (h - half)],
            gated: vec![0; w * (h - half)],
            near: vec![0; w * (h - half)],
            far: vec![0; w * half],
            blur: MedianBlur::new(),
            cc: ConnectedComponents::new(),
            feet: FootFilter::new(),
            above: [vec![0; w], vec![0; w]],
            line_width_m,
            search: line_search,
            band: None,
            stage: Stage::Idle,
            mode: TrackerMode::Normal,
            frame_index: 0,
        }
        .with_given_colour())
    }

    /// h* at the given line colour's hue, if one was given.
    fn with_given_colour(mut self) -> LineTracker {
        if let Some([r, g, b]) = self.params.line_rgb {
            self.hue
                .set_h_ref(Some(rgb_to_hsv_pixel(r, g, b)[0] as f32));
        }
        self
    }

    /// Forgets h*, the floor model and the frame count.
    pub fn reset(&mut self) {
        self.hue = HueModel::new();
        if let Some([r, g, b]) = self.params.line_rgb {
            self.hue
                .set_h_ref(Some(rgb_to_hsv_pixel(r, g, b)[0] as f32));
        }
        self.floor.reset();
        self.band = None;
        self.stage = Stage::Idle;
        self.frame_index = 0;
        self.line_width_m = self.params.line_width_m;
    }

    /// The parameters in force: the caller's, carried over to this camera.
    pub fn params(&self) -> &PerceptionParams {
        &self.params
    }
    pub fn hue_model(&self) -> &HueModel {
        &self.hue
    }
    pub fn hue_model_mut(&mut self) -> &mut HueModel {
        &mut self.hue
    }
    pub fn floor_model(&self) -> &FloorModel {
        &self.floor
    }
    /// Rows `h/2..h` of the colour mask of the last frame (255 / 0), for drawing and
    /// tests; the controller reads the observation, not the masks.
    pub fn color_mask(&self) -> &[u8] {
        &self.color
    }
    /// Rows `h/2..h` of `M_color AND M_floor` before the blur.
    pub fn gated_mask(&self) -> &[u8] {
        &self.gated
    }
    /// Rows `h/2..h` of M_near (Eq. mask).
    pub fn near_mask(&self) -> &[u8] {
        &self.near
    }
    /// Rows `0..h/2` of the far-field mask, valid when the last frame ran the far field.
    pub fn far_mask(&self) -> &[u8] {
        &self.far
    }
    /// First image row of the near masks.
    pub fn near_row_offset(&self) -> usize {
        self.half
    }

    fn check_frame(&self, frame: &RgbdFrame) -> Result<()> {
        frame.validate()?;
        if frame.width as usize != self.width || frame.height as usize != self.height {
            return Err(PerceptionError::Size {
                got_width: frame.width,
                got_height: frame.height,
                width: self.width as u32,
                height: self.height as u32,
            });
        }
        Ok(())
    }

    /// Stage "hsv+masks": Eq. ema on the seed region (unless `mode` freezes h*), then
    /// the colour mask of the near half, `inRange(h* -/+ delta_h, S >= s_min, V >= v_min)`.
    pub fn hsv_masks(&mut self, frame: &RgbdFrame, mode: TrackerMode) -> Result<()> {
        self.stage = Stage::Idle;
        self.check_frame(frame)?;
        self.mode = mode;
        if self.params.hue_seed == HueSeed::BottomCentre {
            self.hue.update(frame, &self.params, mode.hue_frozen());
        }
        let p = &self.params;
        self.band = self
            .hue
            .h_ref()
            .map(|h| HueBand::around(h, p.delta_h_for(mode)));
        match self.band {
            Some(band) => {
                let cm = ColorMask::new(band, p.s_min, p.v_min);
                cm.apply(&frame.rgb[3 * self.width * self.half..], &mut self.color);
            }
            None => self.color.iter_mut().for_each(|c| *c = 0),
        }
        self.stage = Stage::Colour;
        Ok(())
    }

    /// Stage "floor model": Eq. row_ema, the plane fit when due, and the floor gate
    /// applied to the near colour mask (evaluated only where the colour mask is set).
    pub fn floor_stage(&mut self, frame: &RgbdFrame) -> Result<()> {
        if self.stage != Stage::Colour {
            return Err(PerceptionError::StageOrder {
                stage: "floor model",
                needs: "hsv+masks",
            });
        }
        self.stage = Stage::Idle;
        self.check_frame(frame)?;
        self.floor.update(&frame.depth_m, &self.params)?;
        let gate = self.params.floor_gate_for(self.mode);
        let w = self.width;
        let rows = self
            .color
            .chunks_exact(w)
            .zip(self.gated.chunks_exact_mut(w));
        let feet = self.params.remove_object_feet;
        // Twice the gate's tolerance above the floor: an object, not noisy paint.
        let arm = 2.0 * gate.residual_m;
        self.feet.start(w);
        if let (true, Some(band)) = (feet, self.band) {
            let cm = ColorMask::new(band, self.params.s_min, self.params.v_min);
            let [color, gated] = &mut self.above;
            // From as far above as `arm` of height spans at the near half's top row
            // (an object there rises that many rows before it arms its columns).
            let above_rows = self.floor.row_depth_m(self.half).map_or(0, |z| {
                (self.k.fy * arm as f64 / z.max(0.05) as f64).ceil() as usize
            }) + GAP_ROWS as usize;
            for v in self.half.saturating_sub(above_rows)..self.half {
                cm.apply(&frame.rgb[3 * v * w..3 * (v + 1) * w], color);
                self.floor.gate_row(&frame.depth_m, v, gate, color, gated);
                let plane = self.floor.plane_row(v);
                self.feet
                    .row(color, gated, &frame.depth_m[v * w..(v + 1) * w], plane, arm);
            }
        }
        for (r, (crow, grow)) in rows.enumerate() {
            let v = self.half + r;
            self.floor.gate_row(&frame.depth_m, v, gate, crow, grow);
            if feet {
                let plane = self.floor.plane_row(v);
                self.feet
                    .row(crow, grow, &frame.depth_m[v * w..(v + 1) * w], plane, arm);
            }
        }
        self.stage = Stage::Floor;
        Ok(())
    }

    /// Stage "components": Eq. mask's median blur, the largest near blob, the far-field
    /// fallback and the confirmation test.
    pub fn components(&mut self, frame: &RgbdFrame) -> Result<LineObservation> {
        if self.stage != Stage::Floor {
            return Err(PerceptionError::StageOrder {
                stage: "components",
                needs: "floor model",
            });
        }
        self.stage = Stage::Idle;
        self.check_frame(frame)?;
        let p = &self.params;
        let (w, nh) = (self.width, self.height - self.half);
        // Eq. mask
        self.blur
            .apply(&self.gated, &mut self.near, w, nh, p.median_ksize as usize)?;
        self.cc.label(&self.near, w, nh)?;
        let near = self
            .cc
            .largest()
            .map(|s| BlobStats::from_component(s, self.half as u32));
        let near_area = near.map_or(0, |b| b.area_px);
        // The blob's line points, from its own runs (before the far field relabels).
        let points = self.blob_points();
        if p.hue_seed == HueSeed::LineBlob {
            self.learn_hue(frame, near_area >= p.near_min_area_px)?;
        }
        let p = &self.params;
        let mut far = None;
        let source = if near_area >= p.near_min_area_px {
            LineSource::Near
        } else {
            let band = match p.far_delta_h {
                Some(d) => self.hue.h_ref().map(|h| HueBand::around(h, d)),
                None => Some(HueBand {
                    lo: p.far_hue_lo as i32,
                    hi: p.far_hue_hi as i32,
                }),
            };
            match band {
                Some(band) => {
                    ColorMask::new(band, p.s_min, p.v_min)
                        .apply(&frame.rgb[..3 * w * self.half], &mut self.far);
                }
                None => self.far.fill(0),
            }
            if p.far_floor_gate {
                let resid = p.floor_residual_m + p.recovery_residual_extra_m;
                for (v, row) in self.far.chunks_exact_mut(w).enumerate() {
                    for (u, m) in row.iter_mut().enumerate() {
                        if *m != 0 && !self.floor.is_far_floor(&frame.depth_m, u, v, resid) {
                            *m = 0;
                        }
                    }
                }
            }
            self.cc.label(&self.far, w, self.half)?;
            far = self.cc.largest().map(|s| BlobStats::from_component(s, 0));
            if far.is_some_and(|b| b.area_px >= p.far_min_area_px) {
                LineSource::Far
            } else {
                LineSource::Lost
            }
        };
        let confirmation = Confirmation {
            area_ok: near_area >= p.confirm_min_area_px && near_area > 0,
            centroid_low: near.is_some_and(|b| {
                b.centroid_px[1] > (p.confirm_centroid_below_frac * self.height as f32) as f64
            }),
        };
        let near_line = near.as_ref().map(|b| self.near_line(b, points));
        if let (Some(b), Some(nl)) = (near.filter(|_| source == LineSource::Near), near_line) {
            self.learn_width(&b, &nl);
        }
        let obs = LineObservation {
            frame_index: self.frame_index,
            mode: self.mode,
            source,
            near,
            near_line,
            far,
            hue_ref: self.hue.h_ref(),
            hue_band: self.band,
            confirmation,
            plane: self.floor.plane(),
            floor_ready: self.floor.ready(&self.params),
            width: self.width as u32,
        };
        self.frame_index += 1;
        Ok(obs)
    }

    /// `hue_seed = line_blob`: while h* is unknown, the line search of `acquisition` on
    /// this frame (its hue is h* from the next frame on); once known and not frozen,
    /// Eq. ema towards the median hue of the followed near blob's pixels (every 2nd row).
    /// Runs after the near blob was labelled, before the far field relabels.
    fn learn_hue(&mut self, frame: &RgbdFrame, near_followed: bool) -> Result<()> {
        if self.hue.h_ref().is_none() {
            if let Some(search) = self.search.as_mut() {
                let found =
                    search.search(frame, &self.floor, &self.params, &self.k, &self.mount)?;
                if let Some(a) = found {
                    self.hue.observe(a.hue, &self.params);
                }
            }
            return Ok(());
        }
        if self.mode.hue_frozen() || !near_followed {
            return Ok(());
        }
        let Some(label) = self.cc.largest().map(|s| s.label) else {
            return Ok(());
        };
        let (w, off) = (self.width, self.half);
        let mut hist = [0u32; 180];
        let rgb = &frame.rgb;
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % 2 != 0 {
                return;
            }
            let row = &rgb[3 * ((off + y) * w + x0)..3 * ((off + y) * w + x1)];
            for px in row.chunks_exact(3) {
                hist[rgb_to_hsv_pixel(px[0], px[1], px[2])[0] as usize % 180] += 1;
            }
        });
        if let Some(h) = circular_median(&hist) {
            self.hue.observe(h, &self.params);
        }
        Ok(())
    }

    /// The line's width in force, metres (`learn_line_width`: its estimate).
    pub fn line_width_m(&self) -> f64 {
        self.line_width_m
    }

    /// `learn_line_width`: Eq. ema (weight `hue_alpha`) of the followed blob's width on
    /// the floor at its centroid row, in normal mode, where its floor fit runs within
    /// [`WIDTH_MAX_ANGLE_DEG`] of the heading (a cut across a steeper line is mostly its
    /// slant) and the row holds one run clear of the image's edges.
    fn learn_width(&mut self, b: &BlobStats, nl: &NearLine) {
        if !self.params.learn_line_width || self.mode != TrackerMode::Normal {
            return;
        }
        let Some(angle) = nl.floor.map(|f| f.slope.atan()) else {
            return;
        };
        if angle.abs() > WIDTH_MAX_ANGLE_DEG.to_radians() {
            return;
        }
        let (w, off) = (self.width, self.half);
        let v = b.centroid_px[1].round() as usize;
        let measured = v
            .checked_sub(off)
            .and_then(|r| self.near.get(r * w..(r + 1) * w))
            .and_then(|row| line_width_on_floor(row, v as f64 + 0.5, angle, &self.k, &self.mount));
        if let Some(m) = measured.filter(|m| (MIN_LINE_WIDTH_M..=MAX_LINE_WIDTH_M).contains(m)) {
            let a = self.params.hue_alpha as f64;
            self.line_width_m += a * (m - self.line_width_m);
        }
    }

    /// The near blob's line on the floor (`floor_line`) from this frame's M_near.
    /// The largest near blob's line centre on the floor (`NearLine::points`), from the
    /// current labelling of the near mask.
    fn blob_points(&self) -> FloorPoints {
        let mut pts = FloorPoints::default();
        let Some(label) = self.cc.largest().map(|s| s.label) else {
            return pts;
        };
        let (w, off, lw) = (self.width, self.half, self.line_width_m);
        let (k, mount) = (&self.k, &self.mount);
        // Runs come row by row from the top; points are wanted nearest first, and where
        // there are more runs than room, the nearest are kept (a ring of the last ones).
        const CAP: usize = crate::floor_line::MAX_FLOOR_POINTS;
        let mut runs = [(0usize, 0usize, 0usize); CAP];
        let mut n = 0;
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % FIT_ROW_STEP == 0 {
                runs[n % CAP] = (y, x0, x1);
                n += 1;
            }
        });
        for i in (n.saturating_sub(CAP)..n).rev() {
            let (y, x0, x1) = runs[i % CAP];
            let v = (off + y) as f64 + 0.5;
            if let Some(p) = run_centre_on_floor(x0, x1, v, w, k, mount, lw) {
                pts.push(p);
            }
        }
        pts
    }

    fn near_line(&self, b: &BlobStats, points: FloorPoints) -> NearLine {
        let (w, off) = (self.width, self.half);
        // The angle from the cut of the mask's row through the centroid (every line
        // pixel of the row counts, as the cut of a crossing line would).
        let v = b.centroid_px[1].round() as usize;
        let angle_deg = v
            .checked_sub(off)
            .and_then(|r| self.near.get(r * w..(r + 1) * w))
            .and_then(|row| line_angle_deg(row, v as f64, &self.k, &self.mount, self.line_width_m));
        let (top, left) = (b.bbox.y as usize, b.bbox.x as usize);
        let floor = fit_floor_line(
            &self.near,
            w,
            off,
            top..top + b.bbox.height as usize,
            left..left + b.bbox.width as usize,
            FIT_ROW_STEP,
            &self.k,
            &self.mount,
        );
        NearLine {
            angle_deg,
            floor,
            points,
        }
    }

    /// All three stages on one frame.
    pub fn process(&mut self, frame: &RgbdFrame, mode: TrackerMode) -> Result<LineObservation> {
        self.hsv_masks(frame, mode)?;
        self.floor_stage(frame)?;
        self.components(frame)
    }
}
