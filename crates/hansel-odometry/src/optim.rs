//! A small Levenberg-Marquardt least-squares solver, used for the refits on inliers:
//! with a forward-difference Jacobian ([`Lm::minimise`], Sampson refinement of (R, t))
//! or an analytic one ([`Lm::minimise_analytic`], PnP reprojection refinement).
//! Buffers are owned and reused between calls.
//!
//! Step (Eq. "LM"): (J^T J + lambda diag(J^T J)) delta = -J^T r; accepted when the cost
//! sum r^2 drops, lambda shrinks by 10 then, and grows by 10 otherwise.

use hansel_core::nalgebra::{SMatrix, SVector};

#[derive(Clone, Debug, Default)]
pub struct Lm {
    r0: Vec<f64>,
    rk: Vec<f64>,
    jac: Vec<f64>,
    jac_k: Vec<f64>,
}

/// J^T J and J^T r of a row-major m x N Jacobian.
fn normal_equations<const N: usize>(
    jac: &[f64],
    r: &[f64],
) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
    let mut jtj = SMatrix::<f64, N, N>::zeros();
    let mut jtr = SVector::<f64, N>::zeros();
    for (row, &ri) in jac.chunks_exact(N).zip(r) {
        for a in 0..N {
            jtr[a] += row[a] * ri;
            for b in a..N {
                jtj[(a, b)] += row[a] * row[b];
            }
        }
    }
    for a in 0..N {
        for b in 0..a {
            jtj[(a, b)] = jtj[(b, a)];
        }
    }
    (jtj, jtr)
}

impl Lm {
    /// As [`Lm::minimise`], with `f(p, residuals, jacobian)` also writing the
    /// Jacobian of the residuals, row-major (N values per residual, in the same order).
    /// The same damping and acceptance rules; one evaluation per trial step instead of
    /// N + 1.
    pub fn minimise_analytic<const N: usize>(
        &mut self,
        p0: SVector<f64, N>,
        iters: usize,
        mut f: impl FnMut(&SVector<f64, N>, &mut Vec<f64>, &mut Vec<f64>),
    ) -> (SVector<f64, N>, f64) {
        let mut p = p0;
        self.r0.clear();
        self.jac.clear();
        f(&p, &mut self.r0, &mut self.jac);
        let m = self.r0.len();
        let mut cost: f64 = self.r0.iter().map(|v| v * v).sum();
        if m < N || !cost.is_finite() || self.jac.len() != m * N {
            return (p, cost);
        }
        let mut lambda = 1e-3;
        for _ in 0..iters {
            let (jtj, jtr) = normal_equations::<N>(&self.jac, &self.r0);
            let mut improved = false;
            for _ in 0..6 {
                let mut a = jtj;
                for d in 0..N {
                    a[(d, d)] += lambda * jtj[(d, d)].max(1e-12);
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let delta = chol.solve(&(-jtr));
                let pn = p + delta;
                self.rk.clear();
                self.jac_k.clear();
                f(&pn, &mut self.rk, &mut self.jac_k);
                let cn: f64 = self.rk.iter().map(|v| v * v).sum();
                if cn.is_finite() && cn < cost && self.rk.len() == m && self.jac_k.len() == m * N {
                    let converged = (cost - cn) <= 1e-12 * cost;
                    p = pn;
                    cost = cn;
                    std::mem::swap(&mut self.r0, &mut self.rk);
                    std::mem::swap(&mut self.jac, &mut self.jac_k);
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = !converged;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (p, cost)
    }

    /// Minimises sum of squares of `f(p)` (written into the given buffer, same length
    /// every call) from `p0`; returns the optimum and its cost.
    pub fn minimise<const N: usize>(
        &mut self,
        p0: SVector<f64, N>,
        iters: usize,
        mut f: impl FnMut(&SVector<f64, N>, &mut Vec<f64>),
    ) -> (SVector<f64, N>, f64) {
        let mut p = p0;
        self.r0.clear();
        f(&p, &mut self.r0);
        let m = self.r0.len();
        let mut cost: f64 = self.r0.iter().map(|v| v * v).sum();
        if m < N || !cost.is_finite() {
            return (p, cost);
        }
        let mut lambda = 1e-3;
        for _ in 0..iters {
            // Forward-difference Jacobian, column k = (f(p + h e_k) - f(p)) / h.
            self.jac.clear();
            self.jac.resize(m * N, 0.0);
            for k in 0..N {
                let h = 1e-7 * p[k].abs().max(1.0);
                let mut pk = p;
                pk[k] += h;
                self.rk.clear();
                f(&pk, &mut self.rk);
                if self.rk.len() != m {
                    return (p, cost);
                }
                for i in 0..m {
                    self.jac[i * N + k] = (self.rk[i] - self.r0[i]) / h;
                }
            }
            let (jtj, jtr) = normal_equations::<N>(&self.jac, &self.r0);
            let mut improved = false;
            for _ in 0..6 {
                let mut a = jtj;
                for d in 0..N {
                    a[(d, d)] += lambda * jtj[(d, d)].max(1e-12);
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let delta = chol.solve(&(-jtr));
                let pn = p + delta;
                self.rk.clear();
                f(&pn, &mut self.rk);
                let cn: f64 = self.rk.iter().map(|v| v * v).sum();
                if cn.is_finite() && cn < cost && self.rk.len() == m {
                    let converged = (cost - cn) <= 1e-12 * cost;
                    p = pn;
                    cost = cn;
                    std::mem::swap(&mut self.r0, &mut self.rk);
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = !converged;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (p, cost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential() {
        let xs: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let ys: Vec<f64> = xs.iter().map(|x| 2.0 * (-1.3 * x).exp()).collect();
        let mut lm = Lm::default();
        let (p, c) = lm.minimise(SVector::<f64, 2>::new(1.0, -0.5), 50, |p, r| {
            r.extend(xs.iter().zip(&ys).map(|(x, y)| p[0] * (p[1] * x).exp() - y))
        });
        assert!(c < 1e-12, "{c}");
        assert!(
            (p[0] - 2.0).abs() < 1e-5 && (p[1] + 1.3).abs() < 1e-5,
            "{p}"
        );
        let (q, c2) = lm.minimise_analytic(SVector::<f64, 2>::new(1.0, -0.5), 50, |p, r, j| {
            for (x, y) in xs.iter().zip(&ys) {
                let e = (p[1] * x).exp();
                r.push(p[0] * e - y);
                j.extend([e, p[0] * x * e]);
            }
        });
        assert!(c2 < 1e-12, "{c2}");
        assert!((q - p).norm() < 1e-5, "{q} {p}");
    }
}
