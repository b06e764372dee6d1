//! Order-spectrum lines: finding the prominent ones and naming their family (mesh harmonics,
//! shaft orders, sidebands, half mesh).

use super::*;

/// A line of an order spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderLine {
    /// Order re pinion.
    pub order: f64,
    /// Amplitude, channel unit.
    pub amplitude: f64,
    /// Amplitude over the median of its neighbourhood.
    pub prominence: f64,
}
/// Prominent lines of an order spectrum up to `max_order`, strongest first: local maxima (over
/// ±2 bins) standing `opts.prominence` times above the median of their one-order-wide segment.
pub fn find_order_lines(
    order: &[f64],
    amplitude: &[f64],
    max_order: f64,
    opts: &OrderLineOptions,
) -> Vec<OrderLine> {
    let n = order.len().min(amplitude.len());
    if n < 5 {
        return Vec::new();
    }
    // Median per one-order segment (segment s covers [s - 0.5, s + 0.5)).
    let seg_of = |o: f64| (o + 0.5).floor().max(0.0) as usize;
    let segs = order[..n].iter().map(|&o| seg_of(o)).max().unwrap_or(0) + 1;
    let floors: Vec<Option<f64>> = if order[..n].windows(2).all(|w| w[0] <= w[1]) {
        // An order grid: each segment is one run of bins, its median taken in place.
        let mut floors = vec![None; segs];
        let mut start = 0;
        while start < n {
            let s = seg_of(order[start]);
            let len = order[start..n].partition_point(|&o| seg_of(o) == s);
            floors[s] = median(&amplitude[start..start + len]);
            start += len;
        }
        floors
    } else {
        let mut buckets: Vec<Vec<f64>> = vec![Vec::new(); segs];
        for i in 0..n {
            buckets[seg_of(order[i])].push(amplitude[i]);
        }
        buckets.iter().map(|b| median(b)).collect()
    };
    let mut lines = Vec::new();
    for i in 2..n - 2 {
        let (o, a) = (order[i], amplitude[i]);
        if o < opts.min_order || o > max_order || !(a.is_finite() && a > 0.0) {
            continue;
        }
        // The cheap test first: most bins stand nowhere near the prominence above the floor.
        let Some(Some(floor)) = floors.get(seg_of(o)) else {
            continue;
        };
        if !(*floor > 0.0 && a >= opts.prominence * floor) {
            continue;
        }
        let peak =
            (i - 2..=i + 2).all(|j| j == i || amplitude[j] < a || (j > i && amplitude[j] <= a));
        if peak {
            lines.push(OrderLine {
                order: o,
                amplitude: a,
                prominence: a / floor,
            });
        }
    }
    lines.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
    lines.truncate(opts.max_lines);
    lines
}

/// The named family of an order line (orders re pinion shaft; Z1 = the pinion's teeth, the gear
/// shaft at order Z1/Z2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineFamily {
    /// A mesh harmonic k·Z1, k ≥ 1.
    Mesh {
        /// Harmonic.
        k: u32,
    },
    /// A half mesh order (k + ½)·Z1, k ≥ 0 (a hunting or assembly-phase pattern, a tooth every
    /// other revolution).
    HalfMesh {
        /// Whole part.
        k: u32,
    },
    /// A pinion shaft harmonic n, 1 ≤ n ≤ [`SHAFT_HARMONICS`].
    PinionShaft {
        /// Harmonic.
        n: u32,
    },
    /// A gear shaft harmonic n·Z1/Z2, 1 ≤ n ≤ [`SHAFT_HARMONICS`].
    GearShaft {
        /// Harmonic.
        n: u32,
    },
    /// A sideband k·Z1 + j of the mesh at pinion shaft orders, 1 ≤ |j| ≤ [`MESH_SIDEBANDS`].
    PinionSideband {
        /// Mesh harmonic.
        k: u32,
        /// Sideband, pinion shaft orders.
        j: i32,
    },
    /// A sideband k·Z1 + j·Z1/Z2 of the mesh at gear shaft orders, 1 ≤ |j| ≤ [`MESH_SIDEBANDS`].
    GearSideband {
        /// Mesh harmonic.
        k: u32,
        /// Sideband, gear shaft orders.
        j: i32,
    },
}

impl LineFamily {
    /// `mesh 2×`, `half mesh 0.5×`, `pinion shaft 1×`, `gear shaft 2×`, `mesh 1× −2 pinion`,
    /// `mesh 1× +1 gear`.
    pub fn label(&self) -> String {
        let sb = |j: i32| {
            if j < 0 {
                format!("−{}", -j)
            } else {
                format!("+{j}")
            }
        };
        match *self {
            LineFamily::Mesh { k } => format!("mesh {k}×"),
            LineFamily::HalfMesh { k } => format!("half mesh {}×", f64::from(k) + 0.5),
            LineFamily::PinionShaft { n } => format!("pinion shaft {n}×"),
            LineFamily::GearShaft { n } => format!("gear shaft {n}×"),
            LineFamily::PinionSideband { k, j } => format!("mesh {k}× {} pinion", sb(j)),
            LineFamily::GearSideband { k, j } => format!("mesh {k}× {} gear", sb(j)),
        }
    }
}

/// The named family of a line at `order` (re pinion), within `tol` orders: the nearest of the
/// mesh harmonics, half mesh orders, shaft harmonics and mesh sidebands of `kin` (the gear's
/// only when Z2 is known); `None` for a line outside them.
pub fn line_family(order: f64, kin: &Kinematics, tol: f64) -> Option<LineFamily> {
    let z = f64::from(kin.z_pinion);
    if !(order.is_finite() && z > 0.0) {
        return None;
    }
    let g = kin.z_gear.filter(|&z2| z2 > 0).map(|z2| z / f64::from(z2));
    let k_max = ((order + tol) / z).floor() as u32 + 1;
    let mut cands: Vec<(f64, LineFamily)> = Vec::new();
    for k in 1..=k_max {
        cands.push((f64::from(k) * z, LineFamily::Mesh { k }));
    }
    for k in 0..=k_max {
        cands.push(((f64::from(k) + 0.5) * z, LineFamily::HalfMesh { k }));
    }
    for n in 1..=SHAFT_HARMONICS {
        cands.push((f64::from(n), LineFamily::PinionShaft { n }));
        if let Some(g) = g {
            cands.push((f64::from(n) * g, LineFamily::GearShaft { n }));
        }
    }
    let sidebands = (1..=MESH_SIDEBANDS as i32).flat_map(|j| [-j, j]);
    for k in 1..=k_max {
        let mesh = f64::from(k) * z;
        for j in sidebands.clone() {
            cands.push((mesh + f64::from(j), LineFamily::PinionSideband { k, j }));
            if let Some(g) = g {
                cands.push((mesh + f64::from(j) * g, LineFamily::GearSideband { k, j }));
            }
        }
    }
    // The nearest; on a tie the first (mesh before half mesh before shafts before sidebands).
    let mut best: Option<(f64, LineFamily)> = None;
    for (at, fam) in cands {
        let d = (order - at).abs();
        if at > 0.0 && d <= tol && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, fam));
        }
    }
    best.map(|(_, f)| f)
}
