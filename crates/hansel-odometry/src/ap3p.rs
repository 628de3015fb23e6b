//! AP3P, the minimal three-point absolute pose solver (Ke and Roumeliotis, "An
//! Efficient Algebraic Solution to the Perspective-Three-Point Problem", CVPR 2017):
//! three 3D points and their normalised image directions give up to four camera poses
//! through one quartic in the cosine of an auxiliary angle (Ferrari's method, two
//! Newton steps on its roots), each then checked for cheirality.
//!
//! OpenCV parity: this is OpenCV's `ap3p.cpp` and `polynom_solver.cpp` as kornia-3d
//! 0.2.0 (`kornia_3d::pnp::ap3p`, Apache-2.0) ports them to Rust; the arithmetic below
//! is that port's, operation for operation, so that hansel's poses are the same to the
//! bit as when it called kornia-3d (`tests/odometry/ap3p.rs` compares them with the
//! `kornia-parity` feature). Taken in rather than called: kornia-3d brought a
//! linear-algebra stack hansel never ran (a fifth of a cold test build) and allocated
//! on every call; here the caller owns the output.

/// The most poses one sample gives.
pub const MAX_SOLUTIONS: usize = 4;

/// A world-to-camera pose: `X_cam = r X_world + t`, `r[row][col]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ap3pPose {
    pub r: [[f64; 3]; 3],
    pub t: [f64; 3],
}

/// The poses of the camera that sees `world[i]` in the normalised image direction
/// `image[i]` (pixel coordinates through K^-1: x/z, y/z), written to `out` in the
/// solver's order; only those that put all three points in front of the camera.
/// Returns how many were written. Inputs are f32, as kornia-3d's were: the points
/// are rounded to f32 before the solver's f64 arithmetic.
pub fn solve(
    world: &[[f32; 3]; 3],
    image: &[[f32; 2]; 3],
    out: &mut [Ap3pPose; MAX_SOLUTIONS],
) -> usize {
    let world_points: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|k| world[i][k] as f64));
    // Unit bearing vectors (kornia's `prepare_ap3p_inputs` with K = I).
    let mut feature_vectors = [[0.0f64; 3]; 3];
    for i in 0..3 {
        let (mu, mv) = (image[i][0] as f64, image[i][1] as f64);
        let norm = (mu * mu + mv * mv + 1.0).sqrt();
        feature_vectors[i] = [mu / norm, mv / norm, 1.0 / norm];
    }
    // Both as columns: fv[coord][point], wp[coord][point].
    let fv: [[f64; 3]; 3] = std::array::from_fn(|c| std::array::from_fn(|i| feature_vectors[i][c]));
    let wp: [[f64; 3]; 3] = std::array::from_fn(|c| std::array::from_fn(|i| world_points[i][c]));
    let mut solutions_r = [[[0.0f64; 3]; 3]; 4];
    let mut solutions_t = [[0.0f64; 3]; 4];
    let n = ap3p_compute_poses(&fv, &wp, &mut solutions_r, &mut solutions_t);
    let mut written = 0;
    for i in 0..n.max(0) as usize {
        if all_positive_depths(&solutions_r[i], &solutions_t[i], &world_points) {
            out[written] = Ap3pPose {
                r: solutions_r[i],
                t: solutions_t[i],
            };
            written += 1;
        }
    }
    written
}

/// world is laid out as `world_points[point_index][coord]`.
fn all_positive_depths(r: &[[f64; 3]; 3], t: &[f64; 3], world: &[[f64; 3]; 3]) -> bool {
    for point in world {
        let pc0 = r[0][0] * point[0] + r[0][1] * point[1] + r[0][2] * point[2] + t[0];
        let pc1 = r[1][0] * point[0] + r[1][1] * point[1] + r[1][2] * point[2] + t[1];
        let pc2 = r[2][0] * point[0] + r[2][1] * point[1] + r[2][2] * point[2] + t[2];
        if !(pc2 > 0.0 && pc0.is_finite() && pc1.is_finite() && pc2.is_finite()) {
            return false;
        }
    }
    true
}

// Polynomial solvers (degree 2, 3, 4): OpenCV's polynom_solver.cpp.

/// Solve `a·x² + b·x + c = 0`.
///
/// Returns the number of real roots found. Roots are written to `x1, x2`.
/// Caller pre-sizes `x1, x2` storage.
fn solve_deg2(a: f64, b: f64, c: f64, x1: &mut f64, x2: &mut f64) -> i32 {
    let delta = b * b - 4.0 * a * c;
    if delta < 0.0 {
        return 0;
    }
    let inv_2a = 0.5 / a;
    if delta == 0.0 {
        *x1 = -b * inv_2a;
        *x2 = *x1;
        return 1;
    }
    let sqrt_delta = delta.sqrt();
    *x1 = (-b + sqrt_delta) * inv_2a;
    *x2 = (-b - sqrt_delta) * inv_2a;
    2
}

/// Solve `a·x³ + b·x² + c·x + d = 0`. Returns up to 3 real roots.
fn solve_deg3(
    a: f64,
    mut b: f64,
    mut c: f64,
    mut d: f64,
    x0: &mut f64,
    x1: &mut f64,
    x2: &mut f64,
) -> i32 {
    if a == 0.0 {
        if b == 0.0 {
            if c == 0.0 {
                return 0;
            }
            *x0 = -d / c;
            return 1;
        }
        *x2 = 0.0;
        return solve_deg2(b, c, d, x0, x1);
    }

    let inv_a = 1.0 / a;
    b *= inv_a;
    c *= inv_a;
    d *= inv_a;

    let q = (3.0 * c - b * b) / 9.0;
    let r = (9.0 * b * c - 27.0 * d - 2.0 * b * b * b) / 54.0;
    let q3 = q * q * q;
    let d_disc = q3 + r * r;
    let b_3 = b / 3.0;

    if q == 0.0 {
        if r == 0.0 {
            *x0 = -b_3;
            *x1 = *x0;
            *x2 = *x0;
            return 3;
        } else {
            *x0 = (2.0 * r).cbrt() - b_3;
            return 1;
        }
    }

    if d_disc <= 0.0 {
        let theta = (r / (-q3).sqrt()).acos();
        let sqrt_q = (-q).sqrt();
        *x0 = 2.0 * sqrt_q * (theta / 3.0).cos() - b_3;
        *x1 = 2.0 * sqrt_q * ((theta + 2.0 * std::f64::consts::PI) / 3.0).cos() - b_3;
        *x2 = 2.0 * sqrt_q * ((theta + 4.0 * std::f64::consts::PI) / 3.0).cos() - b_3;
        return 3;
    }

    let s = r.abs() + d_disc.sqrt();
    let mut ad = s.cbrt();
    if r < 0.0 {
        ad = -ad;
    }
    let bd = if ad == 0.0 { 0.0 } else { -q / ad };
    *x0 = ad + bd - b_3;
    1
}

/// Solve `a·x⁴ + b·x³ + c·x² + d·x + e = 0`. Returns up to 4 real roots.
#[allow(clippy::too_many_arguments)]
fn solve_deg4(
    a: f64,
    mut b: f64,
    mut c: f64,
    mut d: f64,
    mut e: f64,
    x0: &mut f64,
    x1: &mut f64,
    x2: &mut f64,
    x3: &mut f64,
) -> i32 {
    if a == 0.0 {
        *x3 = 0.0;
        return solve_deg3(b, c, d, e, x0, x1, x2);
    }

    // Safely mutate parameters down to the normalized form.
    let inv_a = 1.0 / a;
    b *= inv_a;
    c *= inv_a;
    d *= inv_a;
    e *= inv_a;

    let b2 = b * b;
    let bc = b * c;
    let b3 = b2 * b;

    let mut r0 = 0.0;
    let mut r1 = 0.0;
    let mut r2 = 0.0;
    let n = solve_deg3(
        1.0,
        -c,
        d * b - 4.0 * e,
        4.0 * c * e - d * d - b2 * e,
        &mut r0,
        &mut r1,
        &mut r2,
    );
    if n == 0 {
        return 0;
    }
    let r2_val = 0.25 * b2 - c + r0;
    let big_r = if r2_val < 0.0 {
        return 0;
    } else {
        r2_val.sqrt()
    };
    let inv_r = 1.0 / big_r;
    let mut nb_real_roots = 0;

    let (d2, e2) = if big_r < 1e-11 {
        let temp = r0 * r0 - 4.0 * e;
        if temp < 0.0 {
            (-1.0, -1.0)
        } else {
            let sqrt_temp = temp.sqrt();
            (
                0.75 * b2 - 2.0 * c + 2.0 * sqrt_temp,
                0.75 * b2 - 2.0 * c - 2.0 * sqrt_temp,
            )
        }
    } else {
        let u = 0.75 * b2 - 2.0 * c - r2_val;
        let v = 0.25 * inv_r * (4.0 * bc - 8.0 * d - b3);
        (u + v, u - v)
    };

    let b_4 = 0.25 * b;
    let r_2 = 0.5 * big_r;

    if d2 >= 0.0 {
        let root_d = d2.sqrt();
        nb_real_roots = 2;
        let d_2 = 0.5 * root_d;
        *x0 = r_2 + d_2 - b_4;
        *x1 = r_2 - d_2 - b_4;
    }

    if e2 >= 0.0 {
        let root_e = e2.sqrt();
        let e_2 = 0.5 * root_e;
        if nb_real_roots == 0 {
            *x0 = -r_2 + e_2 - b_4;
            *x1 = -r_2 - e_2 - b_4;
            nb_real_roots = 2;
        } else {
            *x2 = -r_2 + e_2 - b_4;
            *x3 = -r_2 - e_2 - b_4;
            nb_real_roots = 4;
        }
    }
    nb_real_roots
}

/// Newton-Raphson refinement of real quartic roots, exactly two
/// iterations. Matches OpenCV's `polishQuarticRoots` in ap3p.cpp.
fn polish_quartic_roots(coeffs: &[f64; 5], roots: &mut [f64; 4], nb_roots: i32) {
    for _ in 0..2 {
        // Iterate over the actual root values safely
        for r_val in roots.iter_mut().take(nb_roots as usize) {
            let r = *r_val;
            let error =
                (((coeffs[0] * r + coeffs[1]) * r + coeffs[2]) * r + coeffs[3]) * r + coeffs[4];
            let derivative =
                ((4.0 * coeffs[0] * r + 3.0 * coeffs[1]) * r + 2.0 * coeffs[2]) * r + coeffs[3];

            if derivative.abs() > f64::EPSILON {
                *r_val -= error / derivative;
            }
        }
    }
}

// OpenCV's `computePoses`: the number of real solutions.
fn ap3p_compute_poses(
    feature_vectors: &[[f64; 3]; 3],
    world_points: &[[f64; 3]; 3],
    solutions_r: &mut [[[f64; 3]; 3]; 4],
    solutions_t: &mut [[f64; 3]; 4],
) -> i32 {
    let w1 = [world_points[0][0], world_points[1][0], world_points[2][0]];
    let w2 = [world_points[0][1], world_points[1][1], world_points[2][1]];
    let w3 = [world_points[0][2], world_points[1][2], world_points[2][2]];

    let mut u0 = [0.0; 3];
    for k in 0..3 {
        u0[k] = w1[k] - w2[k];
    }
    let nu0 = norm(&u0);
    let mut k1 = [0.0; 3];
    for k in 0..3 {
        k1[k] = u0[k] / nu0;
    }

    let b1 = [
        feature_vectors[0][0],
        feature_vectors[1][0],
        feature_vectors[2][0],
    ];
    let b2 = [
        feature_vectors[0][1],
        feature_vectors[1][1],
        feature_vectors[2][1],
    ];
    let b3 = [
        feature_vectors[0][2],
        feature_vectors[1][2],
        feature_vectors[2][2],
    ];

    let mut k3 = [0.0; 3];
    cross(&b1, &b2, &mut k3);
    let nk3 = norm(&k3);
    for val in &mut k3 {
        *val /= nk3;
    }
    let mut tz = [0.0; 3];
    cross(&b1, &k3, &mut tz);

    let mut v1 = [0.0; 3];
    cross(&b1, &b3, &mut v1);
    let mut v2 = [0.0; 3];
    cross(&b2, &b3, &mut v2);
    let mut u1 = [0.0; 3];
    for k in 0..3 {
        u1[k] = w1[k] - w3[k];
    }

    let u1k1 = dot(&u1, &k1);
    let k3b3 = dot(&k3, &b3);
    let f11 = k3b3;
    let f13 = dot(&k3, &v1);
    let f15 = -u1k1 * f11;

    let mut nl = [0.0; 3];
    cross(&u1, &k1, &mut nl);
    let delta = norm(&nl);
    for val in &mut nl {
        *val /= delta;
    }
    let f11 = f11 * delta;
    let f13 = f13 * delta;

    let u2k1 = u1k1 - nu0;
    let f21 = dot(&tz, &v2);
    let f22 = nk3 * k3b3;
    let f23 = dot(&k3, &v2);
    let f24 = u2k1 * f22;
    let f25 = -u2k1 * f21;
    let f21 = f21 * delta;
    let f22 = f22 * delta;
    let f23 = f23 * delta;

    let g1 = f13 * f22;
    let g2 = f13 * f25 - f15 * f23;
    let g3 = f11 * f23 - f13 * f21;
    let g4 = -f13 * f24;
    let g5 = f11 * f22;
    let g6 = f11 * f25 - f15 * f21;
    let g7 = -f15 * f24;

    let coeffs = [
        g5 * g5 + g1 * g1 + g3 * g3,
        2.0 * (g5 * g6 + g1 * g2 + g3 * g4),
        g6 * g6 + 2.0 * g5 * g7 + g2 * g2 + g4 * g4 - g1 * g1 - g3 * g3,
        2.0 * (g6 * g7 - g1 * g2 - g3 * g4),
        g7 * g7 - g2 * g2 - g4 * g4,
    ];

    let mut s0 = 0.0;
    let mut s1 = 0.0;
    let mut s2 = 0.0;
    let mut s3 = 0.0;
    let nb_roots = solve_deg4(
        coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4], &mut s0, &mut s1, &mut s2, &mut s3,
    );

    let mut s = [s0, s1, s2, s3];
    polish_quartic_roots(&coeffs, &mut s, nb_roots);

    let mut temp = [0.0; 3];
    cross(&k1, &nl, &mut temp);
    let ck1nl = [
        [k1[0], nl[0], temp[0]],
        [k1[1], nl[1], temp[1]],
        [k1[2], nl[2], temp[2]],
    ];
    let cb1k3tz_t = [
        [b1[0], b1[1], b1[2]],
        [k3[0], k3[1], k3[2]],
        [tz[0], tz[1], tz[2]],
    ];
    let mut b3p = [0.0; 3];
    for k in 0..3 {
        b3p[k] = (delta / k3b3) * b3[k];
    }

    let mut nb_solutions = 0;
    for &ctheta1p in s.iter().take(nb_roots as usize) {
        if ctheta1p.abs() > 1.0 {
            continue;
        }

        let mut stheta1p = (1.0 - ctheta1p * ctheta1p).max(0.0).sqrt();
        if k3b3 < 0.0 {
            stheta1p = -stheta1p;
        }

        let ctheta3 = g1 * ctheta1p + g2;
        let stheta3 = g3 * ctheta1p + g4;
        let ntheta3 = stheta1p / ((g5 * ctheta1p + g6) * ctheta1p + g7);
        let ctheta3 = ctheta3 * ntheta3;
        let stheta3 = stheta3 * ntheta3;

        let c13 = [
            [ctheta3, 0.0, -stheta3],
            [stheta1p * stheta3, ctheta1p, stheta1p * ctheta3],
            [ctheta1p * stheta3, -stheta1p, ctheta1p * ctheta3],
        ];

        let temp_matrix = mat_mult(&ck1nl, &c13);
        let r_mat = mat_mult(&temp_matrix, &cb1k3tz_t);

        let rp3 = [
            w3[0] * r_mat[0][0] + w3[1] * r_mat[1][0] + w3[2] * r_mat[2][0],
            w3[0] * r_mat[0][1] + w3[1] * r_mat[1][1] + w3[2] * r_mat[2][1],
            w3[0] * r_mat[0][2] + w3[1] * r_mat[1][2] + w3[2] * r_mat[2][2],
        ];

        let mut pxstheta1p = [0.0; 3];
        for k in 0..3 {
            pxstheta1p[k] = stheta1p * b3p[k];
        }
        for k in 0..3 {
            solutions_t[nb_solutions][k] = pxstheta1p[k] - rp3[k];
        }

        // Restored transpose: convert internal Camera->World mapping
        // to World->Camera mapping required by the PnP struct.
        for row in 0..3 {
            for col in 0..3 {
                solutions_r[nb_solutions][col][row] = r_mat[row][col];
            }
        }

        nb_solutions += 1;
    }
    nb_solutions as i32
}

#[inline]
fn norm(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[inline]
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross(a: &[f64; 3], b: &[f64; 3], out: &mut [f64; 3]) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = -(a[0] * b[2] - a[2] * b[0]);
    out[2] = a[0] * b[1] - a[1] * b[0];
}

#[inline]
fn mat_mult(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
