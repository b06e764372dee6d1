//! The posterior over the wear grid: normalization, class masses, the interpolated CDF behind the
//! backlash estimate and its interval, and the bound text for the classes still possible.

use crate::model::wear::WearClass;

pub(super) fn normalize(ll: &[f64]) -> Vec<f64> {
    let m = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return vec![1.0 / ll.len() as f64; ll.len()];
    }
    let w: Vec<f64> = ll.iter().map(|l| (l - m).exp()).collect();
    let s: f64 = w.iter().sum();
    w.iter().map(|x| x / s).collect()
}

pub(super) fn class_mass(post: &[f64], classes: &[WearClass]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (p, c) in post.iter().zip(classes) {
        m[class_index(*c)] += p;
    }
    m
}

pub(super) fn class_index(c: WearClass) -> usize {
    WearClass::ALL.iter().position(|x| *x == c).unwrap_or(0)
}

/// Points of the numerical posterior CDF across the grid (in log b).
const CDF_POINTS: usize = 2000;

/// The posterior as a distribution of log b. The grid samples a continuous wear level: between
/// levels the posterior is interpolated linearly in log b, i.e. each level's mass is spread as a
/// tent reaching its neighbours (cut at the ends of the grid, which the estimate never leaves).
/// Class probabilities and the backlash quantiles both come from it, so they agree.
pub(super) struct PosteriorCdf {
    /// log b at the points.
    pub(super) u: Vec<f64>,
    /// Cumulative probability at the points (0 … 1).
    pub(super) cdf: Vec<f64>,
}

impl PosteriorCdf {
    pub(super) fn new(grid: &[f64], post: &[f64]) -> PosteriorCdf {
        let n = grid.len();
        let lg: Vec<f64> = grid.iter().map(|b| b.ln()).collect();
        let (lo, hi) = (lg[0], lg[n - 1]);
        // Tent g: rises from lg[g-1] to lg[g], falls to lg[g+1]; normalized over its part inside.
        let tent = |g: usize, u: f64| -> f64 {
            let left = if g > 0 { lg[g - 1] } else { lg[0] };
            let right = if g + 1 < n { lg[g + 1] } else { lg[n - 1] };
            let h = if u <= lg[g] {
                if lg[g] > left {
                    (u - left) / (lg[g] - left)
                } else {
                    0.0
                }
            } else if right > lg[g] {
                (right - u) / (right - lg[g])
            } else {
                0.0
            };
            let area = 0.5 * ((lg[g] - left) + (right - lg[g]));
            if area > 0.0 { h.max(0.0) / area } else { 0.0 }
        };
        let du = (hi - lo) / CDF_POINTS as f64;
        let mut u = Vec::with_capacity(CDF_POINTS + 1);
        let mut cdf = Vec::with_capacity(CDF_POINTS + 1);
        let mut acc = 0.0;
        let mut prev = 0.0;
        for k in 0..=CDF_POINTS {
            let x = lo + k as f64 * du;
            let d: f64 = post.iter().enumerate().map(|(g, w)| w * tent(g, x)).sum();
            if k > 0 {
                acc += 0.5 * (d + prev) * du;
            }
            prev = d;
            u.push(x);
            cdf.push(acc);
        }
        // Normalize away the quadrature error.
        if acc > 0.0 {
            for c in &mut cdf {
                *c /= acc;
            }
        }
        PosteriorCdf { u, cdf }
    }

    /// Cumulative probability of b ≤ `b_mm`.
    pub(super) fn at(&self, b_mm: f64) -> f64 {
        let x = b_mm.ln();
        let n = self.u.len();
        if x <= self.u[0] {
            return 0.0;
        }
        if x >= self.u[n - 1] {
            return 1.0;
        }
        let k = self.u.partition_point(|&v| v <= x).clamp(1, n - 1);
        let f = (x - self.u[k - 1]) / (self.u[k] - self.u[k - 1]);
        self.cdf[k - 1] + f * (self.cdf[k] - self.cdf[k - 1])
    }

    /// The backlash (mm) at cumulative probability `q`.
    pub(super) fn quantile_mm(&self, q: f64) -> f64 {
        let n = self.u.len();
        let k = self.cdf.partition_point(|&c| c < q).clamp(1, n - 1);
        let (c0, c1) = (self.cdf[k - 1], self.cdf[k]);
        let f = if c1 > c0 { (q - c0) / (c1 - c0) } else { 0.0 };
        (self.u[k - 1] + f * (self.u[k] - self.u[k - 1])).exp()
    }

    /// Probability of each class: light, moderate, severe.
    pub(super) fn class_mass(&self, light_max_mm: f64, moderate_max_mm: f64) -> [f64; 3] {
        let a = self.at(light_max_mm);
        let b = self.at(moderate_max_mm);
        [a, (b - a).max(0.0), (1.0 - b).max(0.0)]
    }
}

#[cfg(test)]
pub(super) fn quantile_mm(grid: &[f64], post: &[f64], q: f64) -> f64 {
    PosteriorCdf::new(grid, post).quantile_mm(q)
}

pub(super) fn class_range_text(
    classes: &[WearClass],
    light_max: f64,
    moderate_max: f64,
) -> Option<String> {
    let has = |c| classes.contains(&c);
    match (
        has(WearClass::Light),
        has(WearClass::Moderate),
        has(WearClass::Severe),
    ) {
        (true, true, true) => None,
        (false, true, true) => Some(format!("b > {light_max} mm")),
        (true, true, false) => Some(format!("b ≤ {moderate_max} mm")),
        (true, false, false) => Some(format!("b ≤ {light_max} mm")),
        (false, false, true) => Some(format!("b > {moderate_max} mm")),
        (false, true, false) => Some(format!("{light_max} < b ≤ {moderate_max} mm")),
        (true, false, true) => None,
        (false, false, false) => None,
    }
}
