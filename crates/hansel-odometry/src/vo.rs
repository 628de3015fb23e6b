//! The VO step: features -> matches -> two-view motion -> pose (the paper's
//! "Lightweight Visual Odometry"), with every buffer owned by [`VisualOdometry`].
//!
//! Per frame: grey (OpenCV BGR2GRAY weights), GFTT corners, ORB descriptors (corners
//! within 31 px of the border dropped), the depth at each kept corner, then against
//! the previous frame: ratio-test matches (query = previous), and the motion
//! T_cur_prev by the selected [`VoMethod`]. A step that cannot be estimated, or whose
//! motion is implausibly large, is a flagged no-update step: the pose is kept and its
//! uncertainty grows. The current frame then becomes the reference for the next one
//! (the motion over a failed step is lost, and flagged).
//!
//! Tracking ([`Tracking`]): the paper (and the reference) match each frame against the
//! previous one, so every step's error adds to the pose. With `tracking = "keyframe"`
//! (hansel) each frame is matched against a keyframe instead, and the step's motion is
//! T_cur_prev = T_cur_kf * T_prev_kf^-1, so the pose error grows per keyframe, not per
//! frame: at 0.2 m/s a frame moves 1 cm, a keyframe is kept for up to
//! `keyframe_max_translation_m` / `keyframe_max_rotation_deg` or until fewer than
//! `keyframe_min_inliers` inliers remain. A failed match against the keyframe falls
//! back to the previous frame; the frame so tracked becomes the new keyframe.

use hansel_core::nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector2, Vector3};
use hansel_core::rng::Rng;
use hansel_core::{is_valid_depth, Intrinsics, Pose2, Pose3, RgbdFrame, Stamp};
use serde::{Deserialize, Serialize};

use crate::camera::{normalise, Distortion};
use crate::essential::five_point::{self, RansacConfig};
use crate::essential::{median, triangulate_depths};
use crate::features::gftt::Gftt;
use crate::features::orb::{Descriptor, OrbExtractor};
use crate::features::{Corner, GrayImage};
use crate::matching::{match_ratio, Match};
use crate::optim::Lm;
use crate::pnp::{self, PnpConfig};
use crate::pose::integration::{PoseIntegrator, PoseUncertainty};
use crate::rotation_only;
use crate::{OdometryError, Result, Tracking, VoMethod, VoParams};
use hansel_core::CameraMount;

/// The model that gave an updated step's motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionModel {
    /// Five-point essential matrix, depth-scaled.
    FivePoint,
    /// PnP on the previous frame's depth.
    Pnp,
    /// Rotation only (low parallax), t = 0.
    RotationOnly,
}

/// Why a step gave no motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoUpdateReason {
    /// The first frame after construction or reset: nothing to match against.
    FirstFrame,
    /// Fewer than `min_features` corners with descriptors in this or the last frame.
    TooFewFeatures,
    /// Fewer than `min_matches` ratio-test matches.
    TooFewMatches,
    /// The solver found no model, or fewer than `min_inliers` inliers.
    SolveFailed,
    /// Too few matches with valid depth to give the translation its scale.
    NoDepth,
    /// The depth ratios disagree (RGB-D method's five-point fallback): the planar twin.
    AmbiguousScale,
    /// The estimate moves or turns the camera more than the step limits.
    Implausible,
}

/// How a step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status", content = "detail")]
pub enum StepOutcome {
    Updated(MotionModel),
    NoUpdate(NoUpdateReason),
}

/// The result of one [`VisualOdometry::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoStep {
    pub stamp: Stamp,
    pub outcome: StepOutcome,
    /// T_cur_prev: X_cur = R X_prev + t (identity on a no-update step).
    pub relative: Pose3,
    /// The robot on the floor, odometry frame (start pose = origin).
    pub robot: Pose2,
    /// T_odom_camera.
    pub camera: Pose3,
    /// Corners with descriptors in this frame.
    pub features: usize,
    pub matches: usize,
    pub inliers: usize,
    /// Metric scale of the five-point translation (five-point steps only).
    pub scale: Option<f64>,
    pub uncertainty: PoseUncertainty,
}

impl VoStep {
    pub fn is_update(&self) -> bool {
        matches!(self.outcome, StepOutcome::Updated(_))
    }
}

/// Features of one frame.
#[derive(Clone, Debug, Default)]
struct FrameFeatures {
    corners: Vec<Corner>,
    desc: Vec<Descriptor>,
    /// Normalised, undistorted coordinates of each corner.
    norm: Vec<Vector2<f64>>,
    /// Depth at each corner (m; 0 where invalid).
    depth: Vec<f32>,
}

impl FrameFeatures {
    /// Room for `n` corners: the three frames' buffers trade places every step, so
    /// each is sized for the most corners up front (no allocation in steady state).
    fn with_capacity(n: usize) -> FrameFeatures {
        FrameFeatures {
            corners: Vec::with_capacity(n),
            desc: Vec::with_capacity(n),
            norm: Vec::with_capacity(n),
            depth: Vec::with_capacity(n),
        }
    }
}

struct Motion {
    r: Matrix3<f64>,
    t: Vector3<f64>,
    model: MotionModel,
    inliers: usize,
    scale: Option<f64>,
}

/// Visual odometry over a stream of RGB-D frames.
pub struct VisualOdometry {
    k: Intrinsics,
    dist: Distortion,
    params: VoParams,
    integrator: PoseIntegrator,
    rng: Rng,
    gray: GrayImage,
    gftt: Gftt,
    orb: OrbExtractor,
    lm: Lm,
    raw_corners: Vec<Corner>,
    prev: FrameFeatures,
    cur: FrameFeatures,
    has_prev: bool,
    /// Keyframe tracking: the keyframe's features, T_prev_kf, and whether the previous
    /// frame is the keyframe itself.
    kf: FrameFeatures,
    prev_from_kf: Pose3,
    prev_is_kf: bool,
    /// Inliers of the first frame tracked against the keyframe (the overlap to keep).
    kf_first_inliers: usize,
    matches: Vec<Match>,
    x1: Vec<Vector2<f64>>,
    x2: Vec<Vector2<f64>>,
    z1: Vec<f32>,
    pts3: Vec<Vector3<f64>>,
    x2_3d: Vec<Vector2<f64>>,
    inlier: Vec<bool>,
    scratch: Vec<f64>,
    /// This step's T_cur_kf and inlier count, when it was tracked against the keyframe.
    tracked_kf: Option<(Pose3, usize)>,
}

/// The frame a step is matched against.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Reference {
    Previous,
    Keyframe,
}

impl VisualOdometry {
    pub fn new(
        intrinsics: Intrinsics,
        mount: CameraMount,
        params: VoParams,
    ) -> Result<VisualOdometry> {
        intrinsics.validate()?;
        mount.validate()?;
        params.validate()?;
        let n = params.max_corners;
        Ok(VisualOdometry {
            k: intrinsics,
            dist: Distortion::default(),
            integrator: PoseIntegrator::new(&mount),
            rng: Rng::derive(params.seed, 0x564F),
            params,
            gray: GrayImage::default(),
            gftt: Gftt::new(),
            orb: OrbExtractor::new(),
            lm: Lm::default(),
            raw_corners: Vec::new(),
            prev: FrameFeatures::with_capacity(n),
            cur: FrameFeatures::with_capacity(n),
            has_prev: false,
            kf: FrameFeatures::with_capacity(n),
            prev_from_kf: Pose3::identity(),
            prev_is_kf: true,
            kf_first_inliers: 0,
            matches: Vec::new(),
            x1: Vec::new(),
            x2: Vec::new(),
            z1: Vec::new(),
            pts3: Vec::new(),
            x2_3d: Vec::new(),
            inlier: Vec::new(),
            scratch: Vec::new(),
            tracked_kf: None,
        })
    }

    /// Sets the lens distortion of the frames (default: none).
    pub fn with_distortion(mut self, dist: Distortion) -> VisualOdometry {
        self.dist = dist;
        self
    }

    pub fn params(&self) -> &VoParams {
        &self.params
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// Forgets the previous frame and returns to the start pose (and the RANSAC seed).
    pub fn reset(&mut self) {
        self.has_prev = false;
        self.prev_is_kf = true;
        self.prev_from_kf = Pose3::identity();
        self.kf_first_inliers = 0;
        self.integrator.reset();
        self.rng = Rng::derive(self.params.seed, 0x564F);
    }

    /// The last frame's corners: descriptors, normalised coordinates and depth (0
    /// where invalid), for a keyframe map (`relocalise.rs`).
    pub fn last_frame(&self) -> (&[Descriptor], &[Vector2<f64>], &[f32]) {
        let f = if self.params.tracking == Tracking::Keyframe && self.prev_is_kf {
            &self.kf
        } else {
            &self.prev
        };
        (&f.desc, &f.norm, &f.depth)
    }

    pub fn robot_pose(&self) -> Pose2 {
        self.integrator.robot()
    }

    pub fn camera_pose(&self) -> Pose3 {
        self.integrator.camera()
    }

    /// One VO step on an RGB-D frame. Errors only for a frame whose size does not
    /// match the intrinsics; everything else is a [`VoStep`].
    pub fn step(&mut self, frame: &RgbdFrame) -> Result<VoStep> {
        frame.validate_for(&self.k)?;
        let (w, h) = (frame.width as usize, frame.height as usize);
        self.gray.set_from_rgb(w, h, &frame.rgb);
        self.extract(Some(&frame.depth_m));
        let out = self.track();
        let step = self.finish(frame.stamp, out);
        self.advance_reference(&step);
        Ok(step)
    }

    /// Makes the current frame the previous one and, in keyframe tracking, decides
    /// whether it also becomes the keyframe.
    fn advance_reference(&mut self, step: &VoStep) {
        if self.params.tracking == Tracking::FrameToFrame {
            std::mem::swap(&mut self.prev, &mut self.cur);
            return;
        }
        if step.is_update() && self.prev_is_kf {
            self.kf_first_inliers = step.inliers;
        }
        let keep = step.is_update()
            && self.tracked_kf.is_some_and(|(cur_from_kf, inliers)| {
                let p = &self.params;
                let angle = cur_from_kf.rotation().angle().to_degrees();
                inliers >= p.keyframe_min_inliers
                    && inliers as f64
                        >= p.keyframe_min_inlier_fraction * self.kf_first_inliers as f64
                    && cur_from_kf.translation().norm() <= p.keyframe_max_translation_m
                    && angle <= p.keyframe_max_rotation_deg
            });
        if keep {
            self.prev_from_kf = self.tracked_kf.expect("kept").0;
            std::mem::swap(&mut self.prev, &mut self.cur);
            self.prev_is_kf = false;
        } else {
            std::mem::swap(&mut self.kf, &mut self.cur);
            self.prev_from_kf = Pose3::identity();
            self.prev_is_kf = true;
        }
    }

    /// One VO step on a grey image without depth (the five-point path can then give
    /// rotation and a unit translation only: see [`crate::two_view`]). Used by
    /// `two_view`; the pose is not integrated.
    pub(crate) fn features_of_gray(&mut self, gray: &GrayImage) -> Result<()> {
        if gray.width != self.k.width as usize || gray.height != self.k.height as usize {
            return Err(OdometryError::Size(format!(
                "image is {} x {}, the camera is {} x {}",
                gray.width, gray.height, self.k.width, self.k.height
            )));
        }
        self.gray.clone_from(gray);
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.extract(None);
        Ok(())
    }

    /// Features of `self.gray` (and depth) into `self.cur`.
    fn extract(&mut self, depth: Option<&[f32]>) {
        let p = &self.params;
        self.gftt.detect(
            &self.gray,
            p.max_corners,
            p.quality,
            p.min_distance,
            &mut self.raw_corners,
        );
        let cur = &mut self.cur;
        self.orb.compute(
            &self.gray,
            &self.raw_corners,
            &mut cur.corners,
            &mut cur.desc,
        );
        cur.norm.clear();
        cur.depth.clear();
        let w = self.gray.width;
        for c in &cur.corners {
            cur.norm
                .push(normalise(&self.k, &self.dist, c.x as f64, c.y as f64));
            let z = depth.map_or(0.0, |d| {
                let i = c.y.round() as usize * w + c.x.round() as usize;
                d.get(i)
                    .copied()
                    .filter(|z| is_valid_depth(*z))
                    .unwrap_or(0.0)
            });
            cur.depth.push(z);
        }
    }

    /// Matches the reference frame's features (the keyframe, or the previous frame) to
    /// the current ones and estimates T_cur_prev.
    fn track(&mut self) -> (std::result::Result<Motion, NoUpdateReason>, usize) {
        self.tracked_kf = None;
        let had_prev = self.has_prev;
        self.has_prev = true;
        if !had_prev {
            return (Err(NoUpdateReason::FirstFrame), 0);
        }
        if self.params.tracking == Tracking::FrameToFrame {
            return self.solve(Reference::Previous);
        }
        if self.prev_is_kf {
            // The previous frame is the keyframe: the step is T_cur_kf itself.
            let (res, nm) = self.solve(Reference::Keyframe);
            if let Ok(m) = &res {
                self.tracked_kf = Some((pose3(&m.r, &m.t), m.inliers));
            }
            return (res, nm);
        }
        // Keyframe tracking with frames in between: T_cur_prev = T_cur_kf * T_prev_kf^-1.
        let (res, nm) = self.solve(Reference::Keyframe);
        match res {
            Ok(mut m) => {
                let cur_from_kf = pose3(&m.r, &m.t);
                let rel = cur_from_kf.compose(&self.prev_from_kf.inverse());
                m.r = rel.rotation().to_rotation_matrix().into_inner();
                if m.model == MotionModel::RotationOnly {
                    // A rotation-only fit has no translation since the keyframe, not
                    // even the part already integrated: the step turns only, and this
                    // frame becomes the keyframe (`tracked_kf` stays None).
                    m.t = Vector3::zeros();
                } else {
                    m.t = rel.translation();
                    self.tracked_kf = Some((cur_from_kf, m.inliers));
                }
                (Ok(m), nm)
            }
            // Too few corners in this frame fail against any reference.
            Err(NoUpdateReason::TooFewFeatures)
                if self.cur.desc.len() < self.params.min_features =>
            {
                (Err(NoUpdateReason::TooFewFeatures), nm)
            }
            Err(_) => self.solve(Reference::Previous),
        }
    }

    /// Matches `reference`'s features to the current frame's and estimates
    /// T_cur_reference by the selected [`VoMethod`].
    fn solve(
        &mut self,
        reference: Reference,
    ) -> (std::result::Result<Motion, NoUpdateReason>, usize) {
        if let Err(e) = self.correspond(reference) {
            return (Err(e), self.matches.len());
        }
        let res = match self.params.method {
            VoMethod::FivePoint => self.five_point(false),
            VoMethod::Rgbd => self.rgbd(),
        };
        (res, self.matches.len())
    }

    /// Ratio-test matches of `reference` (query) to the current frame (train), into
    /// `x1` / `z1` (reference: normalised point, depth) and `x2` (current).
    fn correspond(&mut self, reference: Reference) -> std::result::Result<(), NoUpdateReason> {
        let r = match reference {
            Reference::Previous => &self.prev,
            Reference::Keyframe => &self.kf,
        };
        let p = &self.params;
        self.matches.clear();
        if self.cur.desc.len() < p.min_features || r.desc.len() < p.min_features {
            return Err(NoUpdateReason::TooFewFeatures);
        }
        match_ratio(&r.desc, &self.cur.desc, p.ratio, &mut self.matches);
        if self.matches.len() < p.min_matches {
            return Err(NoUpdateReason::TooFewMatches);
        }
        self.x1.clear();
        self.x2.clear();
        self.z1.clear();
        for m in &self.matches {
            self.x1.push(r.norm[m.query as usize]);
            self.x2.push(self.cur.norm[m.train as usize]);
            self.z1.push(r.depth[m.query as usize]);
        }
        Ok(())
    }

    fn focal(&self) -> f64 {
        0.5 * (self.k.fx + self.k.fy)
    }

    /// Five-point MSAC over the current matches `x1`, `x2` (normalised coordinates),
    /// with at least `min_inliers` inliers.
    fn essential_msac(
        &mut self,
    ) -> std::result::Result<five_point::EssentialEstimate, NoUpdateReason> {
        let p = &self.params;
        let cfg = RansacConfig {
            threshold: p.ransac_threshold_px / self.focal(),
            confidence: p.ransac_confidence,
            max_iters: p.ransac_max_iters,
            refine: p.essential_refine,
        };
        let est = five_point::estimate(
            &self.x1,
            &self.x2,
            &cfg,
            &mut self.rng,
            &mut self.lm,
            &mut self.inlier,
        )
        .ok_or(NoUpdateReason::SolveFailed)?;
        if est.inliers < self.params.min_inliers {
            return Err(NoUpdateReason::SolveFailed);
        }
        Ok(est)
    }

    /// The paper's path: five-point MSAC, recoverPose, depth scale (Eq. "depth scale":
    /// s = median_i z_meas,i / z_tri,i over inliers with both depths positive).
    /// As the RGB-D method's `fallback`, the ratios must also agree.
    fn five_point(&mut self, fallback: bool) -> std::result::Result<Motion, NoUpdateReason> {
        let est = self.essential_msac()?;
        self.scratch.clear();
        for i in 0..self.x1.len() {
            if !self.inlier[i] || self.z1[i] <= 0.0 {
                continue;
            }
            if let Some((zt, _)) = triangulate_depths(&est.r, &est.t, &self.x1[i], &self.x2[i]) {
                if zt > 0.0 {
                    self.scratch.push(self.z1[i] as f64 / zt);
                }
            }
        }
        if self.scratch.len() < self.params.min_scale_points {
            return Err(NoUpdateReason::NoDepth);
        }
        let s = median(&mut self.scratch).ok_or(NoUpdateReason::NoDepth)?;
        if fallback {
            for v in self.scratch.iter_mut() {
                *v = (*v - s).abs();
            }
            let mad = median(&mut self.scratch).unwrap_or(f64::INFINITY);
            let spread = mad / s.abs().max(1e-12);
            if spread.is_nan() || spread > self.params.scale_spread_max {
                return Err(NoUpdateReason::AmbiguousScale);
            }
        }
        Ok(Motion {
            r: est.r,
            t: est.t * s,
            model: MotionModel::FivePoint,
            inliers: est.inliers,
            scale: Some(s),
        })
    }

    /// hansel's RGB-D path: PnP on the reference frame's depth; else rotation-only at
    /// low parallax; else the five-point path with a scale-consistency check (also
    /// where PnP had the depth but failed: on the factory hall's bare floor it still
    /// gives some of the spin's turn, and without it 4 more of 549 campaign episodes
    /// spent their recovery budget).
    fn rgbd(&mut self) -> std::result::Result<Motion, NoUpdateReason> {
        let p = &self.params;
        self.pts3.clear();
        self.x2_3d.clear();
        for i in 0..self.x1.len() {
            let z = self.z1[i] as f64;
            if z >= p.depth_min_m && z <= p.depth_max_m {
                let x = self.x1[i];
                self.pts3.push(Vector3::new(x.x * z, x.y * z, z));
                self.x2_3d.push(self.x2[i]);
            }
        }
        if self.pts3.len() >= p.pnp_min_points {
            let cfg = PnpConfig {
                threshold: p.pnp_threshold_px / self.focal(),
                confidence: p.ransac_confidence,
                max_iters: p.pnp_max_iters,
            };
            if let Some(est) = pnp::estimate(
                &self.pts3,
                &self.x2_3d,
                &cfg,
                &mut self.rng,
                &mut self.lm,
                &mut self.inlier,
            ) {
                if est.inliers >= self.params.pnp_min_inliers {
                    return Ok(Motion {
                        r: est.r,
                        t: est.t,
                        model: MotionModel::Pnp,
                        inliers: est.inliers,
                        scale: None,
                    });
                }
            }
        }
        let p = &self.params;
        if let Some(rot) = rotation_only::estimate(
            &self.x1,
            &self.x2,
            p.rotation_threshold_px / self.focal(),
            p.ransac_confidence,
            p.ransac_max_iters,
            &mut self.rng,
            &mut self.scratch,
        ) {
            if rot.inliers >= p.min_inliers
                && rot.inliers * 2 >= self.x1.len()
                && rot.median_parallax * self.focal() < p.low_parallax_px
            {
                return Ok(Motion {
                    r: rot.r,
                    t: Vector3::zeros(),
                    model: MotionModel::RotationOnly,
                    inliers: rot.inliers,
                    scale: None,
                });
            }
        }
        self.five_point(true)
    }

    fn finish(
        &mut self,
        stamp: Stamp,
        (res, matches): (std::result::Result<Motion, NoUpdateReason>, usize),
    ) -> VoStep {
        let p = &self.params;
        let res = res.and_then(|m| {
            let finite = m.r.iter().all(|v| v.is_finite()) && m.t.iter().all(|v| v.is_finite());
            let angle = crate::pose::nearest_rotation(&m.r).angle().to_degrees();
            if finite && m.t.norm() <= p.max_step_translation_m && angle <= p.max_step_rotation_deg
            {
                Ok(m)
            } else {
                Err(NoUpdateReason::Implausible)
            }
        });
        let (outcome, relative, inliers, scale) = match res {
            Ok(m) => {
                let rel = pose3(&m.r, &m.t);
                self.integrator.apply(&rel, p);
                (StepOutcome::Updated(m.model), rel, m.inliers, m.scale)
            }
            Err(reason) => {
                if reason != NoUpdateReason::FirstFrame {
                    self.integrator.no_update(p);
                }
                (StepOutcome::NoUpdate(reason), Pose3::identity(), 0, None)
            }
        };
        VoStep {
            stamp,
            outcome,
            relative,
            robot: self.integrator.robot(),
            camera: self.integrator.camera(),
            features: self.cur.desc.len(),
            matches,
            inliers,
            scale,
            uncertainty: self.integrator.uncertainty(),
        }
    }

    /// The five-point estimate between the last two images given to
    /// `features_of_gray` (unit translation), with the match count.
    pub(crate) fn two_view_motion(&mut self) -> std::result::Result<TwoViewMotion, NoUpdateReason> {
        self.has_prev = true;
        let feats = [self.prev.desc.len(), self.cur.desc.len()];
        self.correspond(Reference::Previous)?;
        let est = self.essential_msac()?;
        Ok(TwoViewMotion {
            r: est.r,
            t: est.t,
            inliers: est.inliers,
            matches: self.matches.len(),
            features: feats,
        })
    }
}

/// A five-point motion between two images (unit translation).
pub(crate) struct TwoViewMotion {
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
    pub inliers: usize,
    pub matches: usize,
    pub features: [usize; 2],
}

/// [R | t] as a Pose3.
pub fn pose3(r: &Matrix3<f64>, t: &Vector3<f64>) -> Pose3 {
    let q = UnitQuaternion::from_rotation_matrix(&crate::pose::nearest_rotation(r));
    Pose3 {
        iso: Isometry3::from_parts(Translation3::from(*t), q),
    }
}
