//! A library segment's statistics: means per wear level, pooled spreads, the features' effective
//! number of independent directions and their shrunk correlation.

use nalgebra::DMatrix;

use crate::diagnose::{FeatureVector, Library};

/// Settings of the distance.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tuning {
    /// Spread floor, natural-log units.
    pub(super) floor: f64,
    /// Shrinkage of the feature correlation toward the identity (0–1).
    pub(super) shrinkage: f64,
}

impl Tuning {
    pub(super) fn of(cfg: &crate::diagnose::SignatureConfig) -> Tuning {
        Tuning {
            floor: cfg.spread_floor,
            shrinkage: cfg.shrinkage,
        }
    }
}

/// Per-segment statistics of the library: means per grid level, pooled spreads, and the data
/// needed for leave-one-draw-out.
pub(super) struct SegmentStats {
    pub(super) names: Vec<String>,
    /// values[g][r][j]
    pub(super) values: Vec<Vec<Vec<f64>>>,
    /// Spread per feature (pooled within-level SD, floored), inflated for the mean's own error.
    pub(super) spread: Vec<f64>,
    /// Effective number of independent features.
    pub(super) p_eff: f64,
    /// Inverse of the shrunk correlation of the standardized features.
    pub(super) precision: DMatrix<f64>,
}

pub(super) fn segment_stats(
    lib: &Library,
    seg: usize,
    measured: Option<&FeatureVector>,
    tuning: &Tuning,
    leave_out: Option<usize>,
) -> Option<SegmentStats> {
    let floor = tuning.floor;
    let n_g = lib.grid_backlash_mm.len();
    let n_r = lib.draws.len();
    let draws: Vec<usize> = (0..n_r).filter(|&r| Some(r) != leave_out).collect();
    if draws.len() < 2 {
        return None;
    }
    // Features present in every used signature (and in the measurement, if given).
    let first = &lib.get(0, draws[0]).segments.get(seg)?.features;
    let names: Vec<String> = first
        .keys()
        .filter(|k| measured.is_none_or(|m| m.contains_key(*k)))
        .filter(|k| {
            (0..n_g).all(|g| {
                draws
                    .iter()
                    .all(|&r| lib.get(g, r).segments[seg].features.contains_key(*k))
            })
        })
        .cloned()
        .collect();
    if names.is_empty() {
        return None;
    }
    let values: Vec<Vec<Vec<f64>>> = (0..n_g)
        .map(|g| {
            draws
                .iter()
                .map(|&r| {
                    let f = &lib.get(g, r).segments[seg].features;
                    names.iter().map(|k| f[k]).collect()
                })
                .collect()
        })
        .collect();
    let p = names.len();
    let nr = draws.len() as f64;
    // Pooled within-level residuals → variances and the correlation's participation ratio.
    let mut resid = DMatrix::<f64>::zeros(n_g * draws.len(), p);
    let mut row = 0;
    for lvl in &values {
        let mean: Vec<f64> = (0..p)
            .map(|j| lvl.iter().map(|v| v[j]).sum::<f64>() / nr)
            .collect();
        for v in lvl {
            for j in 0..p {
                resid[(row, j)] = v[j] - mean[j];
            }
            row += 1;
        }
    }
    let dof = (n_g as f64 * (nr - 1.0)).max(1.0);
    let var: Vec<f64> = (0..p)
        .map(|j| resid.column(j).iter().map(|x| x * x).sum::<f64>() / dof)
        .collect();
    let spread: Vec<f64> = var
        .iter()
        .map(|v| (v + floor * floor).sqrt() * (1.0 + 1.0 / nr).sqrt())
        .collect();
    // Correlation of the standardized residuals.
    for j in 0..p {
        let s = spread[j];
        for i in 0..resid.nrows() {
            resid[(i, j)] /= s;
        }
    }
    let cov = resid.transpose() * &resid / dof;
    // Shrink toward the identity: more features than draws make the sample correlation singular.
    let a = tuning.shrinkage;
    let shrunk = &cov * (1.0 - a) + DMatrix::<f64>::identity(p, p) * a;
    // The shrunk correlation is symmetric positive definite: Cholesky inverts it.
    let precision = shrunk
        .cholesky()
        .map(|c| c.inverse())
        .unwrap_or_else(|| DMatrix::<f64>::identity(p, p));
    // Participation ratio (Σλ)² / Σλ² of the correlation's eigenvalues = (tr C)² / ‖C‖²_F.
    let trace = cov.trace();
    let frob2 = cov.norm_squared();
    let p_eff = if frob2 > 0.0 {
        (trace * trace / frob2).clamp(1.0, p as f64)
    } else {
        1.0
    };
    Some(SegmentStats {
        names,
        values,
        spread,
        p_eff,
        precision,
    })
}

impl SegmentStats {
    pub(super) fn mean(&self, g: usize) -> Vec<f64> {
        let lvl = &self.values[g];
        let n = lvl.len() as f64;
        (0..self.names.len())
            .map(|j| lvl.iter().map(|v| v[j]).sum::<f64>() / n)
            .collect()
    }

    /// Per-feature shares of the squared Mahalanobis distance of `x` to each level: [g][j]
    /// (z_j (P z)_j, summing to d²).
    pub(super) fn contributions(&self, x: &[f64]) -> Vec<Vec<f64>> {
        (0..self.values.len())
            .map(|g| {
                let m = self.mean(g);
                let z = nalgebra::DVector::from_iterator(
                    x.len(),
                    (0..x.len()).map(|j| (x[j] - m[j]) / self.spread[j]),
                );
                let pz = &self.precision * &z;
                (0..x.len()).map(|j| z[j] * pz[j]).collect()
            })
            .collect()
    }

    /// Squared distance and log-likelihood (−½ d²) of each level for `x`.
    pub(super) fn log_likelihood(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d2: Vec<f64> = self
            .contributions(x)
            .iter()
            .map(|z| z.iter().sum())
            .collect();
        let ll = d2.iter().map(|d| -0.5 * d).collect();
        (d2, ll)
    }
}
