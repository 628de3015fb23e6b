//! `PerceptionParams`: every constant of the line tracker and the obstacle detector, with
//! the paper's Table "params" as the default. Where the paper is silent the value is the
//! reference implementation's (`shared/reference/tick.py`, `Params`), and the field says
//! so. [`TrackerMode`] carries the per-frame recovery relaxation that the controller
//! decides (Algorithm "recovery").

use hansel_core::Intrinsics;
use serde::{Deserialize, Serialize};

use crate::error::{PerceptionError, Result};

/// The focal length, pixels, of the camera that every pixel-valued constant here is
/// stated for: the paper's 640 x 480 camera (fx = fy = 617 px, PROTOCOL.md section 1).
/// [`PerceptionParams::for_camera`] carries them over to another camera.
pub const REFERENCE_FOCAL_PX: f64 = 617.0;

/// How much larger a floor patch looks in camera `k` than in the reference camera,
/// along the image's columns and rows (1.0 for the paper's camera).
pub fn pixel_scale(k: &Intrinsics) -> [f64; 2] {
    [k.fx / REFERENCE_FOCAL_PX, k.fy / REFERENCE_FOCAL_PX]
}

/// `v` pixels of the reference camera in a camera of scale `s`, whole, at least 1.
pub fn scaled_px(v: u32, s: f64) -> u32 {
    ((v as f64 * s).round()).clamp(1.0, u32::MAX as f64) as u32
}

/// What the controller is doing, as far as perception cares.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackerMode {
    /// Nominal following: h* adapts (Eq. ema), nominal thresholds.
    #[default]
    Normal,
    /// Stage 1/2 of recovery: h* is held, and the detection criteria are relaxed
    /// (delta_h + 8, floor tolerance + 0.02 m, gradient ceiling lifted).
    Recovery,
    /// The 0.8 s "post-recovery relax" window: relaxed thresholds, h* adapts again.
    PostRecoveryRelaxed,
}

impl TrackerMode {
    /// True when the relaxed detection criteria apply.
    pub fn relaxed(self) -> bool {
        !matches!(self, TrackerMode::Normal)
    }
    /// True when h* must be held at its latest value.
    pub fn hue_frozen(self) -> bool {
        matches!(self, TrackerMode::Recovery)
    }
}

/// Where h* comes from (Eq. ema's observations).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HueSeed {
    /// The paper's: the saturated pixels of a fixed region at the bottom centre of the
    /// frame (`seed_rows`, `seed_half_width_px`), every frame.
    #[default]
    BottomCentre,
    /// hansel's: the followed near blob's own pixels; while h* is unknown, the most
    /// line-like blob on the floor anywhere in the near half (`acquisition`).
    LineBlob,
}

/// Every perception constant. `Default` is the paper's profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionParams {
    // ---- hue model (Eq. ema)
    /// EMA weight alpha of h* (paper: "alpha controls the adaptation rate"; reference 0.1).
    pub hue_alpha: f32,
    /// Colour band half-width delta_h in OpenCV hue units (0..179) (reference 10).
    pub delta_h: f32,
    /// Saturation floor of the colour masks (reference 80).
    pub s_min: u8,
    /// Value floor of the colour masks (reference 60).
    pub v_min: u8,
    /// Seed region: the bottom `seed_rows` rows ... (reference 40).
    pub seed_rows: u32,
    /// ... and columns `w/2 - seed_half_width_px .. w/2 + seed_half_width_px` (reference 40).
    pub seed_half_width_px: u32,
    /// Saturated seed pixels needed to (re)estimate h* (reference 50).
    pub seed_min_px: u32,
    /// Where h*'s observations come from (paper: the bottom-centre region).
    pub hue_seed: HueSeed,
    /// Read hue medians and Eq. ema around the hue circle (false: the paper's linear
    /// arithmetic, exact for a yellow line; true is needed for a red one).
    pub hue_circular: bool,
    /// The line's colour when the user knows it (sRGB): h* starts at its hue instead of
    /// being learned (none: learned).
    pub line_rgb: Option<[u8; 3]>,
    /// Acquisition (`hue_seed = line_blob` with h* unknown): a blob is line-like when it
    /// is at least this long on the floor ...
    pub acquire_min_length_m: f64,
    /// ... and at most this wide across its own direction (a line of PROTOCOL.md
    /// section 7 is 3-8 cm wide; 2 cm to spare for the blur and the mask's edges) ...
    pub acquire_max_width_m: f64,
    /// ... and at least this wide across its own direction: half the narrowest line
    /// PROTOCOL.md section 7 paints; a thinner streak is a seam, a crack or a glint.
    pub acquire_min_width_m: f64,

    // ---- floor model (Eq. row_ema, plane fit, floor gate)
    /// alpha_g, EMA weight of the per-row floor depth (paper 0.05).
    pub floor_alpha: f32,
    /// Frames before the floor model is trusted for obstacles (paper 20).
    pub floor_warmup_frames: u32,
    /// SVD plane fit cadence in frames (paper 3).
    pub plane_every_frames: u32,
    /// tau: plane-fit candidates lie within this of the row model, metres (reference 0.03).
    pub plane_tau_m: f32,
    /// Candidates are subsampled by a uniform stride to at most this many (reference 4000).
    pub plane_max_points: u32,
    /// Fewer candidates than this keep the previous plane (reference 100).
    pub plane_min_points: u32,
    /// Floor gate: |plane residual| below this, metres (paper 0.02).
    pub floor_residual_m: f32,
    /// Floor gate: |d depth / d row| below this, metres per row (paper 0.04).
    pub floor_gradient_max_m_per_row: f32,
    /// Row median and MAD are taken over every `row_stats_column_stride`-th column. 1 is
    /// the reference exactly; the default 2 halves the floor stage's dominant cost (a
    /// selection per row) and, as g_r is an EMA of the medians, changes the model by
    /// far less than the depth noise. Not in the paper or the reference.
    pub row_stats_column_stride: u32,
    /// A row with at most this fraction of valid depths is "depth-blind" (the floor is
    /// nearer than the sensor's range, or the row dropped out): there the floor gate
    /// passes, so colour alone decides. Not in the paper or the reference (0.05).
    pub blind_row_max_valid_fraction: f32,
    /// The camera mount's floor plane as the plane fit's prior (hansel's; 0 = off, the
    /// paper's unconstrained fit): the first fit takes its candidates within
    /// `plane_tau_m` of the mount's plane, and a fit whose normal tilts more than this
    /// from it, or whose camera height is more than `floor_prior_max_height_m` off the
    /// mount's, is refused. Without it a start facing a box or a wall that fills half
    /// of the near rows moves their medians onto it, the first plane tilts 38 deg
    /// onto the box, and every later fit keeps near that plane: the gate passes a
    /// band of floor for many frames, which the line search then takes for the line.
    pub floor_prior_max_tilt_deg: f64,
    pub floor_prior_max_height_m: f64,

    // ---- masks (Eq. mask) and the far field
    /// Median blur aperture (reference 5; odd, 1..=15).
    pub median_ksize: u32,
    /// Near blobs below this area hand over to the far field, px (paper 500).
    pub near_min_area_px: u32,
    /// Fixed far-field hue band, OpenCV units (reference 15..=40, the yellow line's).
    pub far_hue_lo: u8,
    pub far_hue_hi: u8,
    /// When set, the far-field band is h* +- this instead of the fixed band, so that the
    /// far field sees a line of any colour (none: the fixed band).
    pub far_delta_h: Option<f32>,
    /// Far blobs below this area mean the line is lost, px (reference 50).
    pub far_min_area_px: u32,
    /// The far-field mask keeps only pixels on the floor: within the relaxed plane
    /// residual (`floor_residual_m + recovery_residual_extra_m`) and with the floor's
    /// own vertical depth gradient (`FloorModel::is_far_floor`). Without it any object
    /// in the far band's hues (desks, cardboard, a brown box) is taken for the line
    /// while the line is hidden. Not in the paper or the reference (true).
    pub far_floor_gate: bool,
    /// Clear from the near mask the floor-gated pixels of the line's hue that lie
    /// directly below pixels of that hue standing off the floor: the foot of an object
    /// of the line's colour, not paint (`object_foot`; false: the paper's gate alone).
    pub remove_object_feet: bool,

    // ---- recovery relaxations and the confirmation test (Algorithm "recovery")
    /// delta_h += this in relaxed modes (paper 8).
    pub recovery_delta_h_extra: f32,
    /// Floor residual tolerance += this in relaxed modes, metres (paper 0.02).
    pub recovery_residual_extra_m: f32,
    /// In relaxed modes the gradient ceiling is lifted (paper: "lifted").
    pub recovery_lift_gradient: bool,
    /// Confirmation (a): near blob area at least this, px (paper 900).
    pub confirm_min_area_px: u32,
    /// Confirmation (b): the near blob's centroid row is below this fraction of the
    /// image height, i.e. `cy > frac * h` in image rows (paper 0.45).
    pub confirm_centroid_below_frac: f32,

    // ---- geometric obstacles
    /// k_mad (paper 2.0).
    pub k_mad: f32,
    /// tau_margin, metres (paper 0.05).
    pub obstacle_margin_m: f32,
    /// Minimum blob area, px (paper 140).
    pub obstacle_min_area_px: u32,
    /// Minimum blob width and height in metres at its median depth (paper 0.03).
    pub obstacle_min_size_m: f32,
    /// Consecutive frames a blob must persist (paper 2).
    pub obstacle_persist_frames: u32,
    /// Corridor width as a fraction of the image width, centred (paper: half).
    pub corridor_width_frac: f32,

    // ---- the line's geometry on the floor (`floor_line`)
    /// Width of the painted line, metres (PROTOCOL.md section 3: 0.05). The
    /// confirmation's angle test reads the line's angle from how much wider than this
    /// the mask's row cuts it.
    pub line_width_m: f64,
    /// Learn the line's width from the followed near blob (`LineTracker::line_width_m`),
    /// starting from `line_width_m`: the generators paint lines 3-8 cm wide, and a
    /// 7.4 cm line read with 5 cm looks 47 deg off the heading, which the confirmation
    /// refuses at every angle. false: the paper's fixed width.
    pub learn_line_width: bool,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        PerceptionParams {
            hue_alpha: 0.1,
            delta_h: 10.0,
            s_min: 80,
            v_min: 60,
            seed_rows: 40,
            seed_half_width_px: 40,
            seed_min_px: 50,
            hue_seed: HueSeed::BottomCentre,
            hue_circular: false,
            line_rgb: None,
            acquire_min_length_m: 0.12,
            acquire_max_width_m: 0.10,
            acquire_min_width_m: 0.015,
            floor_alpha: 0.05,
            floor_warmup_frames: 20,
            plane_every_frames: 3,
            plane_tau_m: 0.03,
            plane_max_points: 4000,
            plane_min_points: 100,
            floor_residual_m: 0.02,
            floor_gradient_max_m_per_row: 0.04,
            row_stats_column_stride: 2,
            blind_row_max_valid_fraction: 0.05,
            median_ksize: 5,
            near_min_area_px: 500,
            far_hue_lo: 15,
            far_hue_hi: 40,
            far_delta_h: None,
            far_min_area_px: 50,
            far_floor_gate: true,
            remove_object_feet: false,
            floor_prior_max_tilt_deg: 0.0,
            floor_prior_max_height_m: 0.05,
            recovery_delta_h_extra: 8.0,
            recovery_residual_extra_m: 0.02,
            recovery_lift_gradient: true,
            confirm_min_area_px: 900,
            confirm_centroid_below_frac: 0.45,
            k_mad: 2.0,
            obstacle_margin_m: 0.05,
            obstacle_min_area_px: 140,
            obstacle_min_size_m: 0.03,
            obstacle_persist_frames: 2,
            corridor_width_frac: 0.5,
            line_width_m: 0.05,
            learn_line_width: false,
        }
    }
}

/// The largest pixel count or frame count a parameter may hold.
const MAX_PX: u32 = 100_000_000;

fn check(ok: bool, name: &'static str, why: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(PerceptionError::Param { name, why: why() })
    }
}

fn unit(x: f32) -> bool {
    x.is_finite() && x > 0.0 && x <= 1.0
}

fn non_neg(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}

impl PerceptionParams {
    /// Checks every field's range; the tracker and detector refuse invalid parameters.
    pub fn validate(&self) -> Result<()> {
        let p = self;
        check(unit(p.hue_alpha), "hue_alpha", || {
            format!("{} not in (0, 1]", p.hue_alpha)
        })?;
        check(
            p.delta_h.is_finite() && (0.0..90.0).contains(&p.delta_h),
            "delta_h",
            || format!("{} not in [0, 90)", p.delta_h),
        )?;
        check(
            p.seed_rows > 0 && p.seed_half_width_px > 0,
            "seed_rows",
            || "seed region must not be empty".into(),
        )?;
        // Pixel counts beyond any camera's (about 100 megapixels) are a typo.
        for (name, v) in [
            ("seed_rows", p.seed_rows),
            ("seed_half_width_px", p.seed_half_width_px),
            ("seed_min_px", p.seed_min_px),
            ("floor_warmup_frames", p.floor_warmup_frames),
            ("plane_every_frames", p.plane_every_frames),
            ("plane_max_points", p.plane_max_points),
            ("plane_min_points", p.plane_min_points),
            ("near_min_area_px", p.near_min_area_px),
            ("far_min_area_px", p.far_min_area_px),
            ("confirm_min_area_px", p.confirm_min_area_px),
            ("obstacle_min_area_px", p.obstacle_min_area_px),
            ("obstacle_persist_frames", p.obstacle_persist_frames),
        ] {
            check(v <= MAX_PX, name, || format!("{v}: at most {MAX_PX}"))?;
        }
        check(unit(p.floor_alpha), "floor_alpha", || {
            format!("{} not in (0, 1]", p.floor_alpha)
        })?;
        check(p.plane_every_frames > 0, "plane_every_frames", || {
            "must be positive".into()
        })?;
        check(
            p.plane_tau_m.is_finite() && p.plane_tau_m > 0.0,
            "plane_tau_m",
            || format!("{} must be positive", p.plane_tau_m),
        )?;
        check(
            p.plane_min_points >= 3 && p.plane_max_points >= p.plane_min_points,
            "plane_max_points",
            || {
                format!(
                    "need 3 <= plane_min_points ({}) <= plane_max_points ({})",
                    p.plane_min_points, p.plane_max_points
                )
            },
        )?;
        check(
            p.floor_residual_m.is_finite() && p.floor_residual_m > 0.0,
            "floor_residual_m",
            || format!("{} must be positive", p.floor_residual_m),
        )?;
        check(
            p.floor_gradient_max_m_per_row.is_finite() && p.floor_gradient_max_m_per_row > 0.0,
            "floor_gradient_max_m_per_row",
            || format!("{} must be positive", p.floor_gradient_max_m_per_row),
        )?;
        check(
            p.blind_row_max_valid_fraction.is_finite()
                && (0.0..1.0).contains(&p.blind_row_max_valid_fraction),
            "blind_row_max_valid_fraction",
            || format!("{} not in [0, 1)", p.blind_row_max_valid_fraction),
        )?;
        check(
            (0.0..=90.0).contains(&p.floor_prior_max_tilt_deg),
            "floor_prior_max_tilt_deg",
            || format!("{} not in [0, 90]", p.floor_prior_max_tilt_deg),
        )?;
        check(
            p.floor_prior_max_height_m.is_finite() && p.floor_prior_max_height_m > 0.0,
            "floor_prior_max_height_m",
            || format!("{} must be positive", p.floor_prior_max_height_m),
        )?;
        check(
            (1..=16).contains(&p.row_stats_column_stride),
            "row_stats_column_stride",
            || format!("{} not in 1..=16", p.row_stats_column_stride),
        )?;
        check(
            p.median_ksize % 2 == 1 && p.median_ksize <= 15,
            "median_ksize",
            || format!("{} must be odd and at most 15", p.median_ksize),
        )?;
        check(
            p.far_hue_lo <= p.far_hue_hi && p.far_hue_hi <= 179,
            "far_hue_hi",
            || {
                format!(
                    "band {}..={} must satisfy lo <= hi <= 179",
                    p.far_hue_lo, p.far_hue_hi
                )
            },
        )?;
        check(
            p.recovery_delta_h_extra.is_finite()
                && p.recovery_delta_h_extra >= 0.0
                && p.delta_h + p.recovery_delta_h_extra < 90.0,
            "recovery_delta_h_extra",
            || {
                format!(
                    "{} must be >= 0 with delta_h + extra < 90",
                    p.recovery_delta_h_extra
                )
            },
        )?;
        check(
            non_neg(p.recovery_residual_extra_m),
            "recovery_residual_extra_m",
            || format!("{} must be >= 0", p.recovery_residual_extra_m),
        )?;
        check(
            unit(p.confirm_centroid_below_frac),
            "confirm_centroid_below_frac",
            || format!("{} not in (0, 1]", p.confirm_centroid_below_frac),
        )?;
        check(non_neg(p.k_mad), "k_mad", || {
            format!("{} must be >= 0", p.k_mad)
        })?;
        check(non_neg(p.obstacle_margin_m), "obstacle_margin_m", || {
            format!("{} must be >= 0", p.obstacle_margin_m)
        })?;
        check(
            non_neg(p.obstacle_min_size_m),
            "obstacle_min_size_m",
            || format!("{} must be >= 0", p.obstacle_min_size_m),
        )?;
        check(
            p.obstacle_persist_frames >= 1,
            "obstacle_persist_frames",
            || "must be at least 1".into(),
        )?;
        check(unit(p.corridor_width_frac), "corridor_width_frac", || {
            format!("{} not in (0, 1]", p.corridor_width_frac)
        })?;
        check(
            p.acquire_min_length_m.is_finite() && (0.01..=2.0).contains(&p.acquire_min_length_m),
            "acquire_min_length_m",
            || format!("{} not in [0.01, 2] m", p.acquire_min_length_m),
        )?;
        check(
            p.acquire_max_width_m.is_finite() && (0.01..=2.0).contains(&p.acquire_max_width_m),
            "acquire_max_width_m",
            || format!("{} not in [0.01, 2] m", p.acquire_max_width_m),
        )?;
        check(
            p.acquire_min_width_m.is_finite()
                && (0.0..p.acquire_max_width_m).contains(&p.acquire_min_width_m),
            "acquire_min_width_m",
            || {
                format!(
                    "{} not in [0, acquire_max_width_m = {})",
                    p.acquire_min_width_m, p.acquire_max_width_m
                )
            },
        )?;
        if let Some(d) = p.far_delta_h {
            check(
                d.is_finite() && (0.0..90.0).contains(&d),
                "far_delta_h",
                || format!("{d} not in [0, 90)"),
            )?;
        }
        check(
            p.line_width_m.is_finite() && (0.005..=0.5).contains(&p.line_width_m),
            "line_width_m",
            || format!("{} not in [0.005, 0.5] m", p.line_width_m),
        )?;
        Ok(())
    }

    /// These parameters carried over to camera `k`. Every pixel-valued constant is
    /// stated for the reference camera ([`REFERENCE_FOCAL_PX`]): a floor patch covers
    /// `s_x` times as many columns and `s_y` times as many rows in `k`, so areas scale
    /// by `s_x s_y`, the seed region's rows and columns by `s_y` and `s_x`, and the
    /// depth gradient per row by `1 / s_y`. The median blur's aperture stays: sensor
    /// noise is per pixel whatever the resolution. At the reference camera every value
    /// is unchanged, bit for bit.
    pub fn for_camera(&self, k: &Intrinsics) -> PerceptionParams {
        let [sx, sy] = pixel_scale(k);
        let area = sx * sy;
        PerceptionParams {
            seed_rows: scaled_px(self.seed_rows, sy),
            seed_half_width_px: scaled_px(self.seed_half_width_px, sx),
            seed_min_px: scaled_px(self.seed_min_px, area),
            floor_gradient_max_m_per_row: (self.floor_gradient_max_m_per_row as f64 / sy) as f32,
            near_min_area_px: scaled_px(self.near_min_area_px, area),
            far_min_area_px: scaled_px(self.far_min_area_px, area),
            confirm_min_area_px: scaled_px(self.confirm_min_area_px, area),
            obstacle_min_area_px: scaled_px(self.obstacle_min_area_px, area),
            ..self.clone()
        }
    }

    /// The hue half-width in force in `mode`.
    pub fn delta_h_for(&self, mode: TrackerMode) -> f32 {
        if mode.relaxed() {
            self.delta_h + self.recovery_delta_h_extra
        } else {
            self.delta_h
        }
    }

    /// The floor gate's thresholds in force in `mode`.
    pub fn floor_gate_for(&self, mode: TrackerMode) -> FloorGate {
        if mode.relaxed() {
            FloorGate {
                residual_m: self.floor_residual_m + self.recovery_residual_extra_m,
                gradient_max_m_per_row: if self.recovery_lift_gradient {
                    f32::INFINITY
                } else {
                    self.floor_gradient_max_m_per_row
                },
            }
        } else {
            FloorGate {
                residual_m: self.floor_residual_m,
                gradient_max_m_per_row: self.floor_gradient_max_m_per_row,
            }
        }
    }
}

/// Thresholds of the floor gate for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorGate {
    pub residual_m: f32,
    /// `INFINITY` when the ceiling is lifted.
    pub gradient_max_m_per_row: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_constants_carry_over_to_other_cameras() {
        let p = PerceptionParams::default();
        // The reference camera: every value as written, bit for bit.
        assert_eq!(p.for_camera(&Intrinsics::paper()), p);
        // Half the focal length: a quarter of the area, half the rows, twice the depth
        // change per row.
        let half = Intrinsics::paper().scaled(0.5);
        let q = p.for_camera(&half);
        assert_eq!(q.confirm_min_area_px, 225);
        assert_eq!(q.near_min_area_px, 125);
        assert_eq!((q.seed_rows, q.seed_half_width_px), (20, 20));
        assert!((q.floor_gradient_max_m_per_row - 0.08).abs() < 1e-7);
        assert_eq!(q.median_ksize, p.median_ksize);
        // Never below one pixel.
        assert_eq!(scaled_px(3, 0.01), 1);
    }
}
