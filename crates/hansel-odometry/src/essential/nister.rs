//! Nistér's five-point essential-matrix solver, without heap allocation: up to ten E
//! from five normalised correspondences (Nistér 2004, "An efficient solution to the
//! five-point relative pose problem", section 3), the route of OpenCV's
//! `five-point.cpp`:
//! 1. Null space of the 5 x 9 matrix of Eq. "epipolar" (x2^T E x1 = 0, E row-major as
//!    a 9-vector): E = x X + y Y + z Z + W.
//! 2. The ten cubics in (x, y, z) of det(E) = 0 and the trace constraint
//!    2 E E^T E - tr(E E^T) E = 0, a 10 x 20 matrix over the paper's monomial order
//!    (x^3, y^3, x^2 y, x y^2, x^2 z, x^2, y^2 z, y^2, x y z, x y | x z^2, x z, x,
//!    y z^2, y z, y, z^3, z^2, z, 1).
//! 3. Gauss-Jordan elimination (partial pivoting) of its left 10 x 10 block.
//! 4. Rows e..j of the result give <k> = <e> - z<f>, <l> = <g> - z<h>,
//!    <m> = <i> - z<j>, linear in (x, y, 1) with coefficients of degree 3, 3 and 4 in
//!    z: B(z) (x, y, 1)^T = 0, and det B(z) is the degree-10 polynomial in z.
//! 5. For each of its real roots, (x, y, 1) is the null vector of B(z) (a cross
//!    product of two rows), and E is normalised to unit Frobenius norm.
//!
//! Where this differs from OpenCV, it is for accuracy, measured in the tests:
//! - The null space by Householder QR of A^T (OpenCV: SVD), exact to rounding.
//! - The rows of B(z) orthogonalised against each other (constant factors, det B
//!   unchanged) before the determinant: for small motions the near-skew null space
//!   makes B(z) nearly rank one, and det B would otherwise cancel most of its digits.
//! - Real roots isolated by Rolle's theorem (OpenCV: `solvePoly`'s complex
//!   iteration; a Sturm chain was tried and miscounts clustered roots: its remainders
//!   lose all digits there), then Newton in each bracket.
//! - Each E polished by Gauss-Newton on the ten cubics, which come from the QR basis
//!   alone; a root left with a residual above 1e-9 is no essential matrix (a root of
//!   the rounding error of det B) and is dropped.
//!
//! kornia-3d's `essential_5pt` solves the same system through the eigenvalues of a
//! 10 x 10 action matrix (Stewenius' formulation), by a QR iteration that is most of
//! its cost; on random problems both give the same solutions (see the tests), except
//! where kornia's iteration returns non-solutions or misses some.

use hansel_core::nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector4};

/// At most ten essential matrices solve the five-point problem.
pub const MAX_SOLUTIONS: usize = 10;

/// The real solutions of one five-point problem, unit Frobenius norm, in a buffer
/// the caller keeps across RANSAC draws.
#[derive(Clone, Debug)]
pub struct EssentialCandidates {
    e: [Matrix3<f64>; MAX_SOLUTIONS],
    len: usize,
}

impl Default for EssentialCandidates {
    fn default() -> Self {
        EssentialCandidates {
            e: [Matrix3::zeros(); MAX_SOLUTIONS],
            len: 0,
        }
    }
}

impl EssentialCandidates {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn as_slice(&self) -> &[Matrix3<f64>] {
        &self.e[..self.len]
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn push(&mut self, e: Matrix3<f64>) {
        if self.len < MAX_SOLUTIONS {
            self.e[self.len] = e;
            self.len += 1;
        }
    }
}

/// The essential matrices E with x2_i^T E x1_i = 0 (homogeneous (x, y, 1)) for the
/// five normalised correspondences (x1 previous, x2 current, as
/// `kornia_3d::pose::essential_5pt`), unit Frobenius norm and up to sign, into `out`
/// (cleared first). Degenerate samples (repeated or non-finite points, a
/// rank-deficient constraint matrix) give none; no input panics.
pub fn solve(x1: &[Vector2<f64>; 5], x2: &[Vector2<f64>; 5], out: &mut EssentialCandidates) {
    out.clear();
    let Some(basis) = null_space(x1, x2) else {
        return;
    };
    let mut cm = constraint_matrix(&basis);
    let Some(red) = eliminate(&mut cm) else {
        return;
    };
    // B(z) rows <k>, <l>, <m>: coefficients of x, y (degree 3) and 1 (degree 4).
    let b = orthogonalise([
        bz_row(&red[0], &red[1]),
        bz_row(&red[2], &red[3]),
        bz_row(&red[4], &red[5]),
    ]);
    let mut roots = [0.0; MAX_SOLUTIONS];
    let n = real_roots(&det_bz(&b), &mut roots);
    let basis = basis.map(|v| Matrix3::from_row_slice(&v));
    for &z in &roots[..n] {
        let Some(c) = coordinates_at(&b, z) else {
            continue;
        };
        let (c, f2) = refine(&basis, c);
        let e = assemble(&basis, &c);
        let norm = e.norm();
        // Residual of the ten cubics above 1e-9 at |E| = 1: no essential matrix.
        if f2 < 1e-18 && norm > 0.0 && e.iter().all(|v| v.is_finite()) {
            out.push(e / norm);
        }
    }
}

/// The last four columns of Q in A^T = Q R (A the 5 x 9 matrix of Eq. "epipolar"): an
/// orthonormal basis of the null space of A, as row-major 3 x 3 matrices
/// [X, Y, Z, W]. `None` when A has (numerically) rank below five or is not finite.
fn null_space(x1: &[Vector2<f64>; 5], x2: &[Vector2<f64>; 5]) -> Option<[[f64; 9]; 4]> {
    if !x1
        .iter()
        .chain(x2)
        .all(|p| p.x.is_finite() && p.y.is_finite())
    {
        return None;
    }
    // Columns of A^T; x2^T E x1 = sum_ij x2_i x1_j E_ij.
    let mut a = [[0.0f64; 9]; 5];
    let mut scale = 0.0f64;
    for (col, (p, q)) in a.iter_mut().zip(x1.iter().zip(x2)) {
        *col = [
            q.x * p.x,
            q.x * p.y,
            q.x,
            q.y * p.x,
            q.y * p.y,
            q.y,
            p.x,
            p.y,
            1.0,
        ];
        scale = scale.max(col.iter().map(|v| v * v).sum::<f64>());
    }
    // Coordinates beyond ~1e150 overflow.
    if !scale.is_finite() {
        return None;
    }
    let scale = scale.sqrt();
    // Householder vectors, H_k = I - 2 v_k v_k^T with |v_k| = 1 (zero above k).
    let mut v = [[0.0f64; 9]; 5];
    for k in 0..5 {
        let (done, rest) = a.split_at_mut(k + 1);
        let col = &done[k];
        let norm = col[k..].iter().map(|c| c * c).sum::<f64>().sqrt();
        // A repeated point leaves a zero column.
        if norm <= 1e-10 * scale {
            return None;
        }
        let alpha = if col[k] > 0.0 { -norm } else { norm };
        let vk = &mut v[k];
        vk[k..].copy_from_slice(&col[k..]);
        vk[k] -= alpha;
        // |x - alpha e_k|^2 = 2 norm (norm + |x_k|), never cancels.
        let inv = 1.0 / (2.0 * norm * (norm + col[k].abs())).sqrt();
        vk[k..].iter_mut().for_each(|c| *c *= inv);
        for cj in rest.iter_mut() {
            let d = 2.0 * dot_from(vk, cj, k);
            for (c, &w) in cj[k..].iter_mut().zip(&vk[k..]) {
                *c -= d * w;
            }
        }
    }
    // Q e_j = H_0 H_1 ... H_4 e_j for j = 5..8.
    let mut basis = [[0.0f64; 9]; 4];
    for (j, q) in basis.iter_mut().enumerate() {
        q[5 + j] = 1.0;
        for (k, vk) in v.iter().enumerate().rev() {
            let d = 2.0 * dot_from(vk, q, k);
            for (c, &w) in q[k..].iter_mut().zip(&vk[k..]) {
                *c -= d * w;
            }
        }
    }
    Some(basis)
}

#[inline]
fn dot_from(a: &[f64; 9], b: &[f64; 9], k: usize) -> f64 {
    a[k..].iter().zip(&b[k..]).map(|(x, y)| x * y).sum()
}

/// A polynomial of degree 1 in (x, y, z): coefficients of x, y, z, 1.
type Lin = [f64; 4];
/// Degree 2: x^2, x y, x z, x, y^2, y z, y, z^2, z, 1.
type Quad = [f64; 10];
/// Degree 3, in the paper's column order (see the module note).
type Cubic = [f64; 20];

#[inline(always)]
fn mul_ll(a: &Lin, b: &Lin) -> Quad {
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[0] * b[2] + a[2] * b[0],
        a[0] * b[3] + a[3] * b[0],
        a[1] * b[1],
        a[1] * b[2] + a[2] * b[1],
        a[1] * b[3] + a[3] * b[1],
        a[2] * b[2],
        a[2] * b[3] + a[3] * b[2],
        a[3] * b[3],
    ]
}

#[inline(always)]
fn add_q(a: &Quad, b: &Quad) -> Quad {
    std::array::from_fn(|k| a[k] + b[k])
}

#[inline(always)]
fn sub_q(a: &Quad, b: &Quad) -> Quad {
    std::array::from_fn(|k| a[k] - b[k])
}

/// c += q l.
#[inline(always)]
fn mul_ql_acc(c: &mut Cubic, q: &Quad, l: &Lin) {
    let [xx, xy, xz, x, yy, yz, y, zz, z, o] = *q;
    let [lx, ly, lz, l1] = *l;
    c[0] += xx * lx; // x^3
    c[1] += yy * ly; // y^3
    c[2] += xx * ly + xy * lx; // x^2 y
    c[3] += xy * ly + yy * lx; // x y^2
    c[4] += xx * lz + xz * lx; // x^2 z
    c[5] += xx * l1 + x * lx; // x^2
    c[6] += yy * lz + yz * ly; // y^2 z
    c[7] += yy * l1 + y * ly; // y^2
    c[8] += xy * lz + xz * ly + yz * lx; // x y z
    c[9] += xy * l1 + x * ly + y * lx; // x y
    c[10] += xz * lz + zz * lx; // x z^2
    c[11] += xz * l1 + x * lz + z * lx; // x z
    c[12] += x * l1 + o * lx; // x
    c[13] += yz * lz + zz * ly; // y z^2
    c[14] += yz * l1 + y * lz + z * ly; // y z
    c[15] += y * l1 + o * ly; // y
    c[16] += zz * lz; // z^3
    c[17] += zz * l1 + z * lz; // z^2
    c[18] += z * l1 + o * lz; // z
    c[19] += o * l1; // 1
}

/// The ten cubic constraints on E = x X + y Y + z Z + W: row 0 det(E), rows 1..9 the
/// entries of (E E^T - tr(E E^T) / 2) E, half the trace constraint.
fn constraint_matrix(basis: &[[f64; 9]; 4]) -> [Cubic; 10] {
    let e: [[Lin; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let k = 3 * i + j;
            [basis[0][k], basis[1][k], basis[2][k], basis[3][k]]
        })
    });
    let mut eet = [[[0.0f64; 10]; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            let s = add_q(
                &add_q(&mul_ll(&e[i][0], &e[j][0]), &mul_ll(&e[i][1], &e[j][1])),
                &mul_ll(&e[i][2], &e[j][2]),
            );
            eet[i][j] = s;
            eet[j][i] = s;
        }
    }
    let tr = add_q(&add_q(&eet[0][0], &eet[1][1]), &eet[2][2]);
    let half: Quad = std::array::from_fn(|k| 0.5 * tr[k]);
    for (i, row) in eet.iter_mut().enumerate() {
        row[i] = sub_q(&row[i], &half);
    }
    let mut m = [[0.0f64; 20]; 10];
    for i in 0..3 {
        for j in 0..3 {
            let c = &mut m[1 + 3 * i + j];
            for k in 0..3 {
                mul_ql_acc(c, &eet[i][k], &e[k][j]);
            }
        }
    }
    let cof = [
        sub_q(&mul_ll(&e[1][1], &e[2][2]), &mul_ll(&e[1][2], &e[2][1])),
        sub_q(&mul_ll(&e[1][2], &e[2][0]), &mul_ll(&e[1][0], &e[2][2])),
        sub_q(&mul_ll(&e[1][0], &e[2][1]), &mul_ll(&e[1][1], &e[2][0])),
    ];
    for (q, l) in cof.iter().zip(&e[0]) {
        mul_ql_acc(&mut m[0], q, l);
    }
    m
}

/// Gauss-Jordan elimination of the left 10 x 10 block with partial pivoting. Only
/// rows e..j (4..9) are reduced to the end (the paper: the first four are not needed);
/// returns their right halves, i.e. row r stands for
/// mono_r + sum_c out[r - 4][c] mono_{10 + c} = 0. `None` on a singular block.
fn eliminate(m: &mut [Cubic; 10]) -> Option<[[f64; 10]; 6]> {
    let scale = m
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    // Forward elimination to an upper-triangular left block.
    for k in 0..10 {
        let mut p = k;
        for r in k + 1..10 {
            if m[r][k].abs() > m[p][k].abs() {
                p = r;
            }
        }
        let pivot = m[p][k].abs();
        if pivot.is_nan() || pivot <= 1e-14 * scale {
            return None;
        }
        m.swap(k, p);
        let (top, bottom) = m.split_at_mut(k + 1);
        let pivot = &top[k];
        let inv = 1.0 / pivot[k];
        // Whole rows: the columns left of k are never read again, and a fixed
        // length vectorises.
        for row in bottom.iter_mut() {
            let f = row[k] * inv;
            for (a, b) in row.iter_mut().zip(pivot) {
                *a -= f * b;
            }
        }
    }
    // Back substitution among rows 4..9: row i keeps its pivot and the right half.
    let mut out = [[0.0f64; 10]; 6];
    for i in (4..10).rev() {
        let mut t: [f64; 10] = std::array::from_fn(|c| m[i][10 + c]);
        for c in i + 1..10 {
            let f = m[i][c];
            for (a, b) in t.iter_mut().zip(&out[c - 4]) {
                *a -= f * b;
            }
        }
        let inv = 1.0 / m[i][i];
        t.iter_mut().for_each(|a| *a *= inv);
        out[i - 4] = t;
    }
    Some(out)
}

/// One row of B(z) from reduced rows <e>, <f> (right halves over x z^2, x z, x,
/// y z^2, y z, y, z^3, z^2, z, 1): <e> - z<f>, whose x^2 z terms cancel. Coefficients
/// ascend in z: (x coefficient, y coefficient, constant).
fn bz_row(e: &[f64; 10], f: &[f64; 10]) -> ([f64; 4], [f64; 4], [f64; 5]) {
    (
        [e[2], e[1] - f[2], e[0] - f[1], -f[0]],
        [e[5], e[4] - f[5], e[3] - f[4], -f[3]],
        [e[9], e[8] - f[9], e[7] - f[8], e[6] - f[7], -f[6]],
    )
}

/// A row of B(z): the polynomials in z multiplying x, y and 1.
type BzRow = ([f64; 4], [f64; 4], [f64; 5]);

/// Gram-Schmidt on the rows of B(z) as 13-vectors of coefficients. Subtracting a
/// constant multiple of one row from another leaves det B(z) as it is, but removes
/// the large common part that nearly rank-one B (small motions) would otherwise
/// cancel in the determinant.
fn orthogonalise(b: [BzRow; 3]) -> [BzRow; 3] {
    let to = |r: &BzRow| {
        let mut v = [0.0; 13];
        v[..4].copy_from_slice(&r.0);
        v[4..8].copy_from_slice(&r.1);
        v[8..].copy_from_slice(&r.2);
        v
    };
    let mut v = [to(&b[0]), to(&b[1]), to(&b[2])];
    let dot = |a: &[f64; 13], b: &[f64; 13]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for i in 1..3 {
        for j in 0..i {
            let n2 = dot(&v[j], &v[j]);
            if n2 > 0.0 {
                let a = dot(&v[i], &v[j]) / n2;
                let vj = v[j];
                for (x, y) in v[i].iter_mut().zip(&vj) {
                    *x -= a * y;
                }
            }
        }
    }
    v.map(|v| {
        (
            std::array::from_fn(|k| v[k]),
            std::array::from_fn(|k| v[4 + k]),
            std::array::from_fn(|k| v[8 + k]),
        )
    })
}

/// Polynomial product, coefficients ascending; `C` must be `A + B - 1`.
#[inline(always)]
fn pmul<const A: usize, const B: usize, const C: usize>(a: &[f64; A], b: &[f64; B]) -> [f64; C] {
    let mut c = [0.0; C];
    for (i, &ai) in a.iter().enumerate() {
        for (cj, &bj) in c[i..].iter_mut().zip(b) {
            *cj += ai * bj;
        }
    }
    c
}

/// det B(z), expanded along the constant column; degree 10, ascending.
fn det_bz(b: &[BzRow; 3]) -> [f64; 11] {
    let minor = |r: &BzRow, s: &BzRow| -> [f64; 7] {
        let p: [f64; 7] = pmul(&r.0, &s.1);
        let q: [f64; 7] = pmul(&r.1, &s.0);
        std::array::from_fn(|k| p[k] - q[k])
    };
    let c0: [f64; 11] = pmul(&minor(&b[1], &b[2]), &b[0].2);
    let c1: [f64; 11] = pmul(&minor(&b[0], &b[2]), &b[1].2);
    let c2: [f64; 11] = pmul(&minor(&b[0], &b[1]), &b[2].2);
    std::array::from_fn(|k| c0[k] - c1[k] + c2[k])
}

#[inline(always)]
fn horner(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |v, &c| v * x + c)
}

fn max_abs(p: &[f64]) -> f64 {
    p.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// A power of two above the modulus of every root of the monic p of degree n
/// (Fujiwara's bound 2 max_k |a_{n-k}|^{1/k}, with each k-th root rounded up to a
/// power of two from the exponent bits, so that no `powf` is needed).
fn root_bound(p: &[f64; 11], n: usize) -> f64 {
    let mut m = -60i32;
    for k in 1..=n {
        let a = p[n - k].abs();
        if a > 0.0 {
            // |a| < 2^(e + 1).
            let e = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
            let k = k as i32;
            m = m.max(-(-(e + 1)).div_euclid(k));
        }
    }
    // Roots beyond 2^64 would need E with w ~ 1e-19 |E|: not representable anyway.
    f64::from_bits(((m.min(63) + 1 + 1023) as u64) << 52)
}

/// The real roots of c[0] + c[1] z + ... + c[10] z^10, ascending, into `roots`;
/// returns their number. Isolation by Rolle's theorem: between consecutive real
/// roots of p' (and outside them, up to the root bound) p is monotone, so it has a
/// root there exactly when it changes sign; the roots of p' come the same way from
/// those of p'', down to the linear p^(n-1).
fn real_roots(c: &[f64; 11], roots: &mut [f64; MAX_SOLUTIONS]) -> usize {
    let cmax = max_abs(c);
    if !(cmax > 0.0 && c.iter().all(|v| v.is_finite())) {
        return 0;
    }
    let mut n = 10;
    while n > 0 && c[n].abs() <= 1e-15 * cmax {
        n -= 1;
    }
    if n == 0 {
        return 0;
    }
    // d[k]: the k-th derivative, monic.
    let mut d = [[0.0f64; 11]; 10];
    let inv = 1.0 / c[n];
    for (dk, &ck) in d[0].iter_mut().zip(&c[..n]) {
        *dk = ck * inv;
    }
    d[0][n] = 1.0;
    for k in 1..n {
        let m = n - k;
        let (prev, cur) = d.split_at_mut(k);
        let (prev, cur) = (&prev[k - 1], &mut cur[0]);
        let s = 1.0 / (m + 1) as f64;
        for j in 0..m {
            cur[j] = prev[j + 1] * ((j + 1) as f64 * s);
        }
        cur[m] = 1.0;
    }
    let bound = root_bound(&d[0], n);
    let mut found = [0.0f64; MAX_SOLUTIONS];
    let mut count = 0;
    let r = -d[n - 1][0];
    if r > -bound && r < bound {
        found[0] = r;
        count = 1;
    }
    for k in (0..n - 1).rev() {
        let p = &d[k][..=n - k];
        // Interval ends: the root bound and the critical points (roots of p').
        let ne = count + 2;
        let mut ends = [0.0f64; MAX_SOLUTIONS + 2];
        ends[0] = -bound;
        ends[1..=count].copy_from_slice(&found[..count]);
        ends[count + 1] = bound;
        let mut fe = [0.0f64; MAX_SOLUTIONS + 2];
        let mut dde = [0.0f64; MAX_SOLUTIONS + 2];
        for j in 0..ne {
            (fe[j], dde[j]) = value_and_second(p, ends[j]);
        }
        let mut lanes = Brackets::default();
        count = 0;
        for i in 0..ne - 1 {
            let (a, b, fa, fb) = (ends[i], ends[i + 1], fe[i], fe[i + 1]);
            if fb == 0.0 {
                found[count] = b;
                count += 1;
            } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
                // Start where the parabola at the critical end nearer to zero
                // crosses it: p(c + h) ~ p(c) + p''(c) h^2 / 2.
                let x0 = if i > 0 && (i + 2 == ne || fa.abs() <= fb.abs()) {
                    a + (2.0 * fa / dde[i]).abs().sqrt()
                } else if i + 2 < ne {
                    b - (2.0 * fb / dde[i + 1]).abs().sqrt()
                } else {
                    0.5 * (a + b)
                };
                let x0 = if x0 > a && x0 < b { x0 } else { 0.5 * (a + b) };
                lanes.push(a, b, fa < 0.0, x0);
            }
        }
        lanes.solve(p);
        for &x in &lanes.x[..lanes.len] {
            if count < MAX_SOLUTIONS {
                found[count] = x;
                count += 1;
            }
        }
        // Exact zeros at the ends and bracketed roots come in interval order only
        // after merging: sort, and drop repeats.
        let f = &mut found[..count];
        f.sort_unstable_by(f64::total_cmp);
        let mut m = 0;
        for i in 0..count {
            if m == 0 || found[i] > found[m - 1] {
                found[m] = found[i];
                m += 1;
            }
        }
        count = m;
    }
    roots[..count].copy_from_slice(&found[..count]);
    count
}

/// Brackets (lo, hi) in each of which a monotone p changes sign, solved together:
/// Newton, falling back on bisection when a step leaves the bracket or converges
/// slowly (Numerical Recipes' `rtsafe`). In lockstep, the Horner recurrences of the
/// brackets are independent and overlap in the pipeline, where one after the other
/// each would wait on its own chain of dependent multiply-adds.
#[derive(Default)]
struct Brackets {
    lo: [f64; MAX_SOLUTIONS],
    hi: [f64; MAX_SOLUTIONS],
    lo_negative: [bool; MAX_SOLUTIONS],
    x: [f64; MAX_SOLUTIONS],
    len: usize,
}

impl Brackets {
    fn push(&mut self, lo: f64, hi: f64, lo_negative: bool, x0: f64) {
        if self.len < MAX_SOLUTIONS {
            let i = self.len;
            (self.lo[i], self.hi[i], self.lo_negative[i], self.x[i]) = (lo, hi, lo_negative, x0);
            self.len += 1;
        }
    }

    fn solve(&mut self, p: &[f64]) {
        let n = self.len;
        let mut dx_old: [f64; MAX_SOLUTIONS] = std::array::from_fn(|i| self.hi[i] - self.lo[i]);
        let mut dx = dx_old;
        let mut done = [false; MAX_SOLUTIONS];
        for _ in 0..100 {
            let (mut v, mut d, mut a) = (
                [0.0f64; MAX_SOLUTIONS],
                [0.0; MAX_SOLUTIONS],
                [0.0; MAX_SOLUTIONS],
            );
            let ax = self.x.map(f64::abs);
            for &c in p.iter().rev() {
                for i in 0..n {
                    d[i] = d[i] * self.x[i] + v[i];
                    v[i] = v[i] * self.x[i] + c;
                    a[i] = a[i] * ax[i] + c.abs();
                }
            }
            let mut pending = false;
            for i in 0..n {
                if done[i] {
                    continue;
                }
                let (f, x) = (v[i], self.x[i]);
                // At the rounding level of p (4 eps sum |p_k| |x|^k) further steps
                // would only chase noise.
                if f.abs() <= 4.0 * f64::EPSILON * a[i] {
                    done[i] = true;
                    continue;
                }
                if (f < 0.0) == self.lo_negative[i] {
                    self.lo[i] = x;
                } else {
                    self.hi[i] = x;
                }
                let (lo, hi) = (self.lo[i], self.hi[i]);
                let newton = x - f / d[i];
                let ok = newton > lo && newton < hi && (2.0 * f).abs() <= (dx_old[i] * d[i]).abs();
                let xn = if ok { newton } else { 0.5 * (lo + hi) };
                dx_old[i] = dx[i];
                dx[i] = xn - x;
                self.x[i] = xn;
                // Newton converges quadratically: after a step of 1e-7 |x| the error
                // is at the rounding level (at a multiple root, as good as p allows).
                if (ok && dx[i].abs() <= 1e-7 * xn.abs())
                    || hi - lo <= 2.0 * f64::EPSILON * xn.abs()
                {
                    done[i] = true;
                } else {
                    pending = true;
                }
            }
            if !pending {
                break;
            }
        }
    }
}

/// p(x) and p''(x).
#[inline(always)]
fn value_and_second(p: &[f64], x: f64) -> (f64, f64) {
    let (mut v, mut d, mut dd) = (0.0, 0.0, 0.0);
    for &c in p.iter().rev() {
        dd = dd * x + d;
        d = d * x + v;
        v = v * x + c;
    }
    (v, 2.0 * dd)
}

/// The null-space coordinates of E at a root z: (x, y, 1) is the null vector of
/// B(z), the largest cross product of two of its rows (each scaled to unit size
/// first, so that a large z cannot overflow). c = (v0, v1, v2 z, v2) keeps the
/// homogeneous form, without a division by v2; |c| = 1 is |E| = 1 (orthonormal basis).
fn coordinates_at(b: &[BzRow; 3], z: f64) -> Option<Vector4<f64>> {
    let rows: [[f64; 3]; 3] = std::array::from_fn(|i| {
        let r = [horner(&b[i].0, z), horner(&b[i].1, z), horner(&b[i].2, z)];
        let s = max_abs(&r);
        if s > 0.0 {
            r.map(|v| v / s)
        } else {
            r
        }
    });
    let cross = |a: &[f64; 3], c: &[f64; 3]| {
        [
            a[1] * c[2] - a[2] * c[1],
            a[2] * c[0] - a[0] * c[2],
            a[0] * c[1] - a[1] * c[0],
        ]
    };
    let norm2 = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let mut v = cross(&rows[0], &rows[1]);
    for w in [cross(&rows[0], &rows[2]), cross(&rows[1], &rows[2])] {
        if norm2(&w) > norm2(&v) {
            v = w;
        }
    }
    unit(Vector4::new(v[0], v[1], v[2] * z, v[2]))
}

fn unit(c: Vector4<f64>) -> Option<Vector4<f64>> {
    let n = c.norm();
    if n > 0.0 && n.is_finite() {
        Some(c / n)
    } else {
        None
    }
}

#[inline]
fn assemble(basis: &[Matrix3<f64>; 4], c: &Vector4<f64>) -> Matrix3<f64> {
    basis[0] * c[0] + basis[1] * c[1] + basis[2] * c[2] + basis[3] * c[3]
}

/// The ten constraints at E: det E and 2 E E^T E - tr(E E^T) E.
fn residual(e: &Matrix3<f64>) -> (f64, Matrix3<f64>) {
    let s = e * e.transpose();
    (e.determinant(), s * e * 2.0 - e * s.trace())
}

fn residual_norm2(e: &Matrix3<f64>) -> f64 {
    let (d, t) = residual(e);
    d * d + t.norm_squared()
}

/// Gauss-Newton on the ten cubic constraints in the homogeneous coordinates c
/// (|c| = 1), from the root of det B(z); returns c and the squared residual. The
/// elimination loses digits when it is ill-conditioned (small motions), the
/// constraints themselves come from the QR basis alone, so a step or two restores
/// full precision; most roots need none. A step is kept only if it lowers the
/// residual, so a poor start cannot make a candidate worse.
fn refine(basis: &[Matrix3<f64>; 4], mut c: Vector4<f64>) -> (Vector4<f64>, f64) {
    let mut e = assemble(basis, &c);
    let mut f2 = residual_norm2(&e);
    for _ in 0..8 {
        // Converged to |F| < 1e-14 (or NaN).
        if f2.is_nan() || f2 <= 1e-28 {
            break;
        }
        // Jacobian columns, the derivatives along each basis matrix H:
        // d det = <cof E, H>, d(2 S E - tr(S) E) = 2 (H E^T E + E H^T E + S H)
        // - 2 <E, H> E - tr(S) H, S = E E^T.
        let s = e * e.transpose();
        let p = e.transpose() * e;
        let tr = s.trace();
        let cof = Matrix3::from_columns(&[
            e.column(1).cross(&e.column(2)),
            e.column(2).cross(&e.column(0)),
            e.column(0).cross(&e.column(1)),
        ]);
        let mut j = SMatrix::<f64, 10, 4>::zeros();
        for (k, h) in basis.iter().enumerate() {
            let dt = (h * p + e * h.transpose() * e + s * h) * 2.0 - e * (2.0 * e.dot(h)) - h * tr;
            j[(0, k)] = cof.dot(h);
            j.fixed_view_mut::<9, 1>(1, k)
                .copy_from_slice(dt.as_slice());
        }
        let (det, t) = residual(&e);
        let f = SVector::<f64, 10>::from_iterator(std::iter::once(det).chain(t.iter().copied()));
        // Normal equations plus tr(J^T J) c c^T: no step along the scale direction,
        // in which the homogeneous constraints are flat.
        let jt = j.transpose();
        let n = jt * j;
        let n = n + c * c.transpose() * n.trace();
        let Some(ch) = n.cholesky() else {
            break;
        };
        let Some(c2) = unit(c - ch.solve(&(jt * f))) else {
            break;
        };
        let e2 = assemble(basis, &c2);
        let f22 = residual_norm2(&e2);
        if f22.is_nan() || f22 >= f2 {
            break;
        }
        let step = (c2 - c).amax();
        (c, e, f2) = (c2, e2, f22);
        if step < 1e-13 {
            break;
        }
    }
    (c, f2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::essential::skew;
    use hansel_core::nalgebra::{Rotation3, Unit, Vector3};
    use hansel_core::rng::Rng;

    struct Problem {
        x1: [Vector2<f64>; 5],
        x2: [Vector2<f64>; 5],
        e: Matrix3<f64>,
    }

    fn unit_vector(rng: &mut Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian());
            if v.norm() > 1e-3 {
                return v.normalize();
            }
        }
    }

    /// X2 = R X1 + t, |angle(R)| < max_angle, |t| in t_range, five points 1-8 m in
    /// front of the first camera, in front of and in view of the second.
    fn problem(rng: &mut Rng, max_angle: f64, t_range: (f64, f64)) -> Problem {
        let axis = Unit::new_normalize(unit_vector(rng));
        let r = *Rotation3::from_axis_angle(&axis, rng.range(0.0, max_angle)).matrix();
        let t = unit_vector(rng) * rng.range(t_range.0, t_range.1);
        let mut x1 = [Vector2::zeros(); 5];
        let mut x2 = [Vector2::zeros(); 5];
        let mut i = 0;
        while i < 5 {
            let z = rng.range(1.0, 8.0);
            let p = Vector3::new(rng.range(-0.6, 0.6) * z, rng.range(-0.45, 0.45) * z, z);
            let q = r * p + t;
            if q.z < 0.5 || (q.x / q.z).abs() > 1.0 || (q.y / q.z).abs() > 1.0 {
                continue;
            }
            x1[i] = Vector2::new(p.x / p.z, p.y / p.z);
            x2[i] = Vector2::new(q.x / q.z, q.y / q.z);
            i += 1;
        }
        let e = skew(&t) * r;
        Problem {
            x1,
            x2,
            e: e / e.norm(),
        }
    }

    /// Relative Frobenius distance up to sign and scale.
    fn dist(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        let (a, b) = (a / a.norm(), b / b.norm());
        (a - b).norm().min((a + b).norm())
    }

    fn residuals(e: &Matrix3<f64>, p: &Problem) -> (f64, f64, f64) {
        let epi =
            p.x1.iter()
                .zip(&p.x2)
                .map(|(a, b)| {
                    Vector3::new(b.x, b.y, 1.0)
                        .dot(&(e * Vector3::new(a.x, a.y, 1.0)))
                        .abs()
                })
                .fold(0.0, f64::max);
        let eet = e * e.transpose();
        let trace = (2.0 * eet * e - eet.trace() * e).norm();
        (epi, e.determinant().abs(), trace)
    }

    #[cfg(feature = "kornia-parity")]
    fn kornia(p: &Problem) -> Vec<Matrix3<f64>> {
        use kornia_algebra::Vec2F64;
        let s1: [Vec2F64; 5] = std::array::from_fn(|k| Vec2F64::new(p.x1[k].x, p.x1[k].y));
        let s2: [Vec2F64; 5] = std::array::from_fn(|k| Vec2F64::new(p.x2[k].x, p.x2[k].y));
        kornia_3d::pose::essential_5pt(&s1, &s2)
            .into_iter()
            .map(|m| {
                let cols: [f64; 9] = m.into();
                Matrix3::from_column_slice(&cols)
            })
            .filter(|m| m.iter().all(|v| v.is_finite()) && m.norm() > 0.0)
            .collect()
    }

    /// Problems whose true E is among the candidates (1e-6), and the worst residuals
    /// over all candidates.
    fn check_true_e(problems: &[Problem], label: &str) -> (usize, [f64; 3]) {
        let mut out = EssentialCandidates::new();
        let mut hits = 0;
        let mut worst = [0.0f64; 3];
        let mut total = 0;
        for p in problems {
            solve(&p.x1, &p.x2, &mut out);
            total += out.len();
            let best = out
                .as_slice()
                .iter()
                .map(|e| dist(e, &p.e))
                .fold(f64::INFINITY, f64::min);
            if best < 1e-6 {
                hits += 1;
            }
            for e in out.as_slice() {
                assert!((e.norm() - 1.0).abs() < 1e-12);
                let (a, b, c) = residuals(e, p);
                worst = [worst[0].max(a), worst[1].max(b), worst[2].max(c)];
            }
        }
        println!(
            "{label}: true E found in {hits}/{} problems, {total} candidates, worst \
             |x2^T E x1| {:.1e}, |det E| {:.1e}, trace constraint {:.1e}",
            problems.len(),
            worst[0],
            worst[1],
            worst[2]
        );
        (hits, worst)
    }

    fn general_problems() -> Vec<Problem> {
        let mut rng = Rng::new(2004);
        (0..2000)
            .map(|_| problem(&mut rng, 30f64.to_radians(), (0.1, 1.0)))
            .collect()
    }

    #[test]
    fn finds_the_true_essential_matrix_and_only_valid_ones() {
        let problems = general_problems();
        let (hits, worst) = check_true_e(&problems, "general");
        assert!(hits * 100 >= problems.len() * 99, "{hits}");
        assert!(worst.iter().all(|&w| w < 1e-8), "{worst:?}");
    }

    #[test]
    fn finds_the_true_essential_matrix_of_small_robot_motions() {
        let mut rng = Rng::new(20);
        let problems: Vec<Problem> = (0..1000)
            .map(|_| problem(&mut rng, 1f64.to_radians(), (0.01, 0.05)))
            .collect();
        let (hits, worst) = check_true_e(&problems, "small motion");
        assert!(hits * 100 >= problems.len() * 99, "{hits}");
        assert!(worst.iter().all(|&w| w < 1e-8), "{worst:?}");
    }

    /// Every kornia candidate has a match in ours within 1e-6 (up to sign) and vice
    /// versa, in at least 98 % of the problems. The mismatches are sorted by cause;
    /// on this seed nearly all are kornia's: eigenvalues of its QR iteration that are
    /// no solution at all (the constraints far from zero), or solutions it gets less
    /// accurately than 1e-6. (`--features kornia-parity`: kornia-3d is not built
    /// otherwise.)
    #[cfg(feature = "kornia-parity")]
    #[test]
    fn matches_kornias_solution_set() {
        let problems = general_problems();
        let mut out = EssentialCandidates::new();
        let (mut agree, mut ours_total, mut theirs_total) = (0, 0, 0);
        let (mut spurious, mut inaccurate, mut we_miss, mut they_miss) = (0, 0, 0, 0);
        for p in &problems {
            solve(&p.x1, &p.x2, &mut out);
            let ours = out.as_slice();
            let theirs = kornia(p);
            ours_total += ours.len();
            theirs_total += theirs.len();
            let nearest = |e: &Matrix3<f64>, set: &[Matrix3<f64>]| {
                set.iter().map(|f| dist(e, f)).fold(f64::INFINITY, f64::min)
            };
            let mut same = true;
            for e in &theirs {
                let d = nearest(e, ours);
                if d < 1e-6 {
                    continue;
                }
                same = false;
                let (_, det, trace) = residuals(&(e / e.norm()), p);
                if det.max(trace) > 1e-6 {
                    spurious += 1;
                } else if d < 1e-3 {
                    inaccurate += 1;
                } else {
                    we_miss += 1;
                }
            }
            for e in ours {
                let d = nearest(e, &theirs);
                if d >= 1e-6 {
                    same = false;
                    if d >= 1e-3 {
                        they_miss += 1;
                    }
                }
            }
            if same {
                agree += 1;
            }
        }
        println!(
            "kornia parity: {agree}/{} identical candidate sets ({ours_total} candidates \
             ours, {theirs_total} kornia's); kornia's unmatched: {spurious} not essential, \
             {inaccurate} within 1e-3 of ours, {we_miss} solutions we miss; ours unmatched: \
             {they_miss} solutions kornia misses",
            problems.len()
        );
        assert!(agree * 100 >= problems.len() * 98, "{agree}");
        assert!(we_miss * 1000 <= problems.len(), "{we_miss}");
    }

    fn assert_roots(c: &[f64; 11], want: &[f64], tol: f64) {
        let mut roots = [0.0; MAX_SOLUTIONS];
        let n = real_roots(c, &mut roots);
        assert_eq!(&roots[..n].len(), &want.len(), "{:?}", &roots[..n]);
        for (r, w) in roots[..n].iter().zip(want) {
            assert!((r - w).abs() <= tol * w.abs().max(1.0), "{r} vs {w}");
        }
    }

    #[test]
    fn real_roots_of_known_polynomials() {
        // (z + 3)(z + 0.5)(z - 0.25)(z - 2)(z - 7)(z - 7.001)(z^2 + 1)(z^2 + z / 2 + 4).
        let mut c = [0.0; 11];
        c[0] = 1.0;
        let factors: [&[f64]; 8] = [
            &[3.0, 1.0],
            &[0.5, 1.0],
            &[-0.25, 1.0],
            &[-2.0, 1.0],
            &[-7.0, 1.0],
            &[-7.001, 1.0],
            &[1.0, 0.0, 1.0],
            &[4.0, 0.5, 1.0],
        ];
        for f in factors {
            let prev = c;
            c = [0.0; 11];
            for (i, &a) in prev.iter().enumerate() {
                for (j, &b) in f.iter().enumerate() {
                    if i + j < 11 {
                        c[i + j] += a * b;
                    }
                }
            }
        }
        assert_roots(&c, &[-3.0, -0.5, 0.25, 2.0, 7.0, 7.001], 1e-11);
        // A det B(z) of the kornia parity problems with three real roots within 2e-4,
        // which a Sturm chain counted as one; roots by exact rational arithmetic.
        let c = [
            7.946943152317067,
            92.48413612133058,
            179.65373698247095,
            -192.30571786695322,
            -400.0332098782727,
            394.4013597405711,
            146.25932249840744,
            -322.2103779303095,
            347.38050505655104,
            -227.74111302879848,
            52.7226711181896,
        ];
        let want = [
            -0.5274808269624549,
            -0.5273084771268802,
            -0.5272528232910262,
            -0.1129069017511061,
            1.8685410903717052,
            1.9847022344547538,
        ];
        assert_roots(&c, &want, 1e-9);
        // Constant, zero and non-finite polynomials have no roots.
        let mut none = [0.0; 11];
        assert_roots(&none, &[], 0.0);
        none[0] = 2.0;
        assert_roots(&none, &[], 0.0);
        none[3] = f64::NAN;
        assert_roots(&none, &[], 0.0);
    }

    #[test]
    fn degenerate_samples_give_no_or_finite_candidates() {
        let mut out = EssentialCandidates::new();
        let mut rng = Rng::new(5);
        let good = problem(&mut rng, 0.3, (0.2, 1.0));
        let finite = |out: &EssentialCandidates| {
            out.as_slice()
                .iter()
                .all(|e| e.iter().all(|v| v.is_finite()) && (e.norm() - 1.0).abs() < 1e-9)
        };
        solve(&good.x1, &good.x2, &mut out);
        assert!(!out.is_empty());
        // Repeated points.
        let same = [good.x1[0]; 5];
        let same2 = [good.x2[0]; 5];
        solve(&same, &same2, &mut out);
        assert!(out.is_empty());
        let mut rep = (good.x1, good.x2);
        rep.0[3] = rep.0[1];
        rep.1[3] = rep.1[1];
        solve(&rep.0, &rep.1, &mut out);
        assert!(out.is_empty());
        // Non-finite coordinates.
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e200] {
            let mut x1 = good.x1;
            x1[2].y = bad;
            solve(&x1, &good.x2, &mut out);
            assert!(finite(&out), "{bad}");
            if !bad.is_finite() {
                assert!(out.is_empty());
            }
            let mut x2 = good.x2;
            x2[4].x = bad;
            solve(&good.x1, &x2, &mut out);
            assert!(finite(&out), "{bad}");
        }
        solve(&[Vector2::zeros(); 5], &[Vector2::zeros(); 5], &mut out);
        assert!(out.is_empty());
        // Collinear points in both images, no motion, and a random mess.
        let line: [Vector2<f64>; 5] =
            std::array::from_fn(|i| Vector2::new(0.1 * i as f64 - 0.2, 0.05 * i as f64));
        let line2: [Vector2<f64>; 5] = std::array::from_fn(|i| line[i] * 1.1);
        solve(&line, &line2, &mut out);
        assert!(finite(&out));
        solve(&good.x1, &good.x1, &mut out);
        assert!(finite(&out));
        for _ in 0..2000 {
            let a: [Vector2<f64>; 5] =
                std::array::from_fn(|_| Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)));
            let b: [Vector2<f64>; 5] = std::array::from_fn(|i| {
                if rng.uniform() < 0.2 {
                    a[i]
                } else {
                    Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
                }
            });
            solve(&a, &b, &mut out);
            assert!(finite(&out));
            assert!(out.len() <= MAX_SOLUTIONS);
        }
    }
}
