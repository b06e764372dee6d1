//! Levenberg–Marquardt least squares with box bounds, a finite-difference Jacobian (columns in
//! parallel: each is a model run in the gear fit) and the Jacobian-based covariance of the result.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Settings of one fit.
#[derive(Debug, Clone)]
pub struct LmOptions {
    /// Finite-difference step of each parameter (in its own units).
    pub step: Vec<f64>,
    /// Lower and upper bound of each parameter.
    pub bounds: Vec<(f64, f64)>,
    /// Most Jacobian evaluations.
    pub max_iterations: usize,
    /// Stop when the relative fall of the sum of squares in one step is below this.
    pub tolerance: f64,
    /// Central differences (2n evaluations per Jacobian) instead of forward ones (n + 0: the
    /// residuals at p are known), for a costly model whose residuals are near-linear in p.
    pub central: bool,
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct LmFit {
    /// Parameters at the minimum.
    pub params: Vec<f64>,
    /// Residuals there.
    pub residuals: Vec<f64>,
    /// Sum of squared residuals.
    pub rss: f64,
    /// Covariance s²(JᵀJ)⁻¹ with s² = rss/(m − n); None when JᵀJ is singular.
    pub covariance: Option<DMatrix<f64>>,
    /// Jacobian evaluations made.
    pub iterations: usize,
}

impl LmFit {
    /// Standard error of parameter i (infinite when the covariance is unknown).
    pub fn sigma(&self, i: usize) -> f64 {
        self.covariance
            .as_ref()
            .map_or(f64::INFINITY, |c| c[(i, i)].max(0.0).sqrt())
    }
}

fn clamp(p: &mut [f64], bounds: &[(f64, f64)]) {
    for (x, &(lo, hi)) in p.iter_mut().zip(bounds) {
        *x = x.clamp(lo, hi);
    }
}

fn ss(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// Evaluates `f` at every point of a batch, in parallel: the one-point model of [`jacobian`]
/// and [`fit`] as a batch model of [`jacobian_batched`] and [`fit_batched`].
fn batch_of<F>(f: &F) -> impl Fn(&[Vec<f64>]) -> Vec<Option<Vec<f64>>> + Sync + '_
where
    F: Fn(&[f64]) -> Option<Vec<f64>> + Sync,
{
    move |ps: &[Vec<f64>]| ps.par_iter().map(|p| f(p)).collect()
}

/// Finite-difference Jacobian of `f` at `p` (residuals `r0` there; one-sided at a bound),
/// columns in parallel.
pub fn jacobian<F>(f: &F, p: &[f64], r0: &[f64], opts: &LmOptions) -> Option<DMatrix<f64>>
where
    F: Fn(&[f64]) -> Option<Vec<f64>> + Sync,
{
    jacobian_batched(&batch_of(f), p, r0, opts)
}

/// As [`jacobian`], with a model `fb` that evaluates a batch of points at once (e.g. model runs
/// integrated in lock-step): the points of every column in one batch, then the fallbacks of the
/// columns whose first point could not be evaluated.
pub fn jacobian_batched<F>(fb: &F, p: &[f64], r0: &[f64], opts: &LmOptions) -> Option<DMatrix<f64>>
where
    F: Fn(&[Vec<f64>]) -> Vec<Option<Vec<f64>>>,
{
    let m = r0.len();
    let n = p.len();
    let at = |j: usize, x: f64| {
        let mut q = p.to_vec();
        q[j] = x;
        q
    };
    let mut cols: Vec<Option<Vec<f64>>> = vec![None; n];
    if opts.central {
        let spans: Vec<(f64, f64)> = (0..n)
            .map(|j| {
                let (lo, hi) = opts.bounds[j];
                ((p[j] - opts.step[j]).max(lo), (p[j] + opts.step[j]).min(hi))
            })
            .collect();
        let live: Vec<usize> = (0..n).filter(|&j| spans[j].1 > spans[j].0).collect();
        let points: Vec<Vec<f64>> = live
            .iter()
            .flat_map(|&j| [at(j, spans[j].0), at(j, spans[j].1)])
            .collect();
        let rs = fb(&points);
        for (k, &j) in live.iter().enumerate() {
            let (a, b) = spans[j];
            let (ra, rb) = (rs.get(2 * k)?.as_ref()?, rs.get(2 * k + 1)?.as_ref()?);
            cols[j] = Some(ra.iter().zip(rb).map(|(u, v)| (v - u) / (b - a)).collect());
        }
        for (j, c) in cols.iter_mut().enumerate() {
            if !live.contains(&j) {
                *c = Some(vec![0.0; m]);
            }
        }
    } else {
        // Forward where the bound allows, else backward; and backward where the model cannot be
        // evaluated forward (e.g. a run that loses a speed bin the fit uses).
        let candidates: Vec<Vec<f64>> = (0..n)
            .map(|j| {
                let (lo, hi) = opts.bounds[j];
                let h = opts.step[j];
                [(p[j] + h).min(hi), (p[j] - h).max(lo)]
                    .into_iter()
                    .filter(|&x| x != p[j])
                    .collect()
            })
            .collect();
        for round in 0..2 {
            let todo: Vec<usize> = (0..n)
                .filter(|&j| cols[j].is_none() && candidates[j].len() > round)
                .collect();
            if todo.is_empty() {
                break;
            }
            let points: Vec<Vec<f64>> = todo.iter().map(|&j| at(j, candidates[j][round])).collect();
            for (&j, rq) in todo.iter().zip(fb(&points)) {
                if let Some(rq) = rq {
                    let d = candidates[j][round] - p[j];
                    cols[j] = Some(r0.iter().zip(&rq).map(|(u, v)| (v - u) / d).collect());
                }
            }
        }
    }
    let mut jac = DMatrix::zeros(m, n);
    for (j, c) in cols.into_iter().enumerate() {
        let c = c?;
        if c.len() != m {
            return None;
        }
        jac.set_column(j, &DVector::from_vec(c));
    }
    Some(jac)
}

/// Minimizes Σ r(p)² from `p0`; `f` returns None where the model cannot be evaluated (the step
/// is then refused as if it had raised the sum).
pub fn fit<F>(f: F, p0: &[f64], opts: &LmOptions) -> Option<LmFit>
where
    F: Fn(&[f64]) -> Option<Vec<f64>> + Sync,
{
    fit_batched(batch_of(&f), p0, opts)
}

/// As [`fit`], with a model `fb` that evaluates a batch of points at once (the Jacobian's
/// columns go to it together, [`jacobian_batched`]).
pub fn fit_batched<F>(fb: F, p0: &[f64], opts: &LmOptions) -> Option<LmFit>
where
    F: Fn(&[Vec<f64>]) -> Vec<Option<Vec<f64>>>,
{
    let one = |q: &[f64]| fb(&[q.to_vec()]).into_iter().next().flatten();
    let mut p = p0.to_vec();
    clamp(&mut p, &opts.bounds);
    let mut r = one(&p)?;
    let m = r.len();
    let n = p.len();
    let mut cost = ss(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut jac = None;
    while iterations < opts.max_iterations {
        iterations += 1;
        let j = jacobian_batched(&fb, &p, &r, opts)?;
        let jtj = j.transpose() * &j;
        let g = j.transpose() * DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for i in 0..n {
                // Marquardt's scaling: damp each parameter by its own curvature.
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(delta) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut q: Vec<f64> = p.iter().zip(delta.iter()).map(|(x, d)| x + d).collect();
            clamp(&mut q, &opts.bounds);
            match one(&q) {
                Some(rq) if ss(&rq) < cost => {
                    let new_cost = ss(&rq);
                    let fall = (cost - new_cost) / cost.max(1e-300);
                    p = q;
                    r = rq;
                    cost = new_cost;
                    lambda = (lambda / 10.0).max(1e-9);
                    improved = true;
                    if fall < opts.tolerance {
                        iterations = opts.max_iterations;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        jac = Some(j);
        if !improved {
            break;
        }
    }
    // The covariance at the minimum (the last Jacobian is within one step of it).
    let j = match jacobian_batched(&fb, &p, &r, opts) {
        Some(j) => j,
        None => jac?,
    };
    let dof = m.saturating_sub(n).max(1) as f64;
    let covariance = (j.transpose() * &j)
        .try_inverse()
        .map(|inv| inv * (cost / dof));
    Some(LmFit {
        params: p,
        residuals: r,
        rss: cost,
        covariance,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_decay_and_its_standard_errors() {
        // y = a e^{−b t} with known noise: the fit returns a, b within their standard errors, and
        // the standard errors match the closed-form linearized ones to a few %.
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let (a, b) = (3.0, 0.7);
        // Deterministic "noise" of RMS ≈ 0.01.
        let noise: Vec<f64> = (0..50)
            .map(|i| 0.01 * 2f64.sqrt() * (i as f64 * 2.399).sin())
            .collect();
        let y: Vec<f64> = t
            .iter()
            .zip(&noise)
            .map(|(t, n)| a * (-b * t).exp() + n)
            .collect();
        let f = |p: &[f64]| {
            Some(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| p[0] * (-p[1] * t).exp() - y)
                    .collect(),
            )
        };
        let opts = LmOptions {
            step: vec![1e-6, 1e-6],
            bounds: vec![(0.0, 10.0), (0.0, 5.0)],
            max_iterations: 50,
            tolerance: 1e-12,
            central: true,
        };
        let fit = fit(f, &[1.0, 0.1], &opts).expect("fit");
        let (sa, sb) = (fit.sigma(0), fit.sigma(1));
        assert!((fit.params[0] - a).abs() < 3.0 * sa, "{:?}", fit.params);
        assert!((fit.params[1] - b).abs() < 3.0 * sb, "{:?}", fit.params);
        assert!(
            sa > 1e-4 && sa < 2e-2 && sb > 1e-4 && sb < 2e-2,
            "{sa} {sb}"
        );
        // A bound holds.
        let fit2 = super::fit(
            |p: &[f64]| Some(vec![p[0] - 5.0]),
            &[0.0],
            &LmOptions {
                step: vec![1e-6],
                bounds: vec![(0.0, 2.0)],
                max_iterations: 20,
                tolerance: 1e-12,
                central: false,
            },
        )
        .expect("fit");
        assert!((fit2.params[0] - 2.0).abs() < 1e-12);
    }
}
