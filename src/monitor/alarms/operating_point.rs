//! Operating points: which baseline a recording is judged against (speed, regime, torque).

use super::*;

/// The regime of a recording as stored: its dominant regime (`drive`, `coast`, `float`) when it
/// holds ≥ 80 % of the time, else `mixed` (a test cycle).
pub fn regime_label(t: &TorqueFeatures) -> &'static str {
    let f = &t.regime_fractions;
    if f.drive.max(f.coast).max(f.float) < 0.8 {
        "mixed"
    } else {
        t.regime.as_str()
    }
}

/// Where a recording ran, as the alarm rules compare it (rule 0 of the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// Mean pinion speed, rpm.
    pub speed_rpm: f64,
    /// [`regime_label`]; `None` without a torque channel or a stated torque.
    pub regime: Option<String>,
    /// Mean input torque, N·m.
    pub torque_nm: Option<f64>,
    /// Drive, coast and float fractions.
    pub fractions: Option<[f64; 3]>,
}

impl OperatingPoint {
    /// The operating point of a recording's features.
    pub fn of(op: &OperatingPointFeatures) -> OperatingPoint {
        let t = op.torque.as_ref();
        OperatingPoint {
            speed_rpm: op.speed_rpm_mean,
            regime: t.map(|t| regime_label(t).to_string()),
            torque_nm: t.map(|t| t.torque_nm_mean),
            fractions: t.map(|t| {
                let f = &t.regime_fractions;
                [f.drive, f.coast, f.float]
            }),
        }
    }

    /// How far `self` is from `point`, as a fraction of the widest band it uses (≤ 1); `None`
    /// when it is not at that point: another regime, a speed or torque outside the bands, a
    /// torque on one side only.
    pub fn distance(&self, point: &OperatingPoint, o: &OperatingPointOptions) -> Option<f64> {
        if self.regime != point.regime {
            return None;
        }
        let speed_band = o.speed_tolerance * point.speed_rpm.abs();
        let mut d = if speed_band > 0.0 {
            (self.speed_rpm - point.speed_rpm).abs() / speed_band
        } else if self.speed_rpm == point.speed_rpm {
            0.0
        } else {
            f64::INFINITY
        };
        match (self.torque_nm, point.torque_nm) {
            (None, None) => {}
            (Some(t), Some(tp)) => {
                let band = (o.torque_tolerance * tp.abs()).max(o.torque_floor_nm);
                d = d.max((t - tp).abs() / band);
            }
            _ => return None,
        }
        if self.regime.as_deref() == Some("mixed")
            && let (Some(f), Some(fp)) = (self.fractions, point.fractions)
        {
            for (a, b) in f.iter().zip(&fp) {
                d = d.max((a - b).abs() / o.fraction_tolerance);
            }
        }
        (d <= 1.0).then_some(d)
    }

    /// `2304 rpm, mixed cycle (drive 34 %, coast 33 %, float 33 %), mean 30.6 N·m`,
    /// `1311 rpm, drive, mean 284.0 N·m`, `1790 rpm, no torque`.
    pub fn label(&self) -> String {
        let mut s = format!("{:.0} rpm", self.speed_rpm);
        match (&self.regime, self.torque_nm) {
            (Some(r), Some(t)) if r == "mixed" => {
                if let Some([d, c, f]) = self.fractions {
                    s += &format!(
                        ", mixed cycle (drive {:.0} %, coast {:.0} %, float {:.0} %)",
                        100.0 * d,
                        100.0 * c,
                        100.0 * f
                    );
                } else {
                    s += ", mixed cycle";
                }
                s += &format!(", mean {t:.1} N·m");
            }
            (Some(r), Some(t)) => s += &format!(", {r}, mean {t:.1} N·m"),
            _ => s += ", no torque",
        }
        s
    }
}

/// The operating point of `scope`/`key` that `here` belongs to (the nearest that matches), or
/// a new one opened by recording `rec_id`: its id and values.
pub(super) fn operating_point_for(
    tx: &mut dyn Sql,
    scope: &str,
    key: i64,
    rec_id: i64,
    here: &OperatingPoint,
    o: &OperatingPointOptions,
) -> DbResult<(i64, OperatingPoint)> {
    let points: Vec<(i64, OperatingPoint)> = tx
        .query(
            "SELECT id, speed_rpm, regime, torque_nm, drive_fraction, coast_fraction,
                float_fraction
             FROM operating_points WHERE scope = ?1 AND scope_key = ?2 ORDER BY id",
            vals![scope, key],
        )?
        .iter()
        .map(|r| {
            let fr: (Option<f64>, Option<f64>, Option<f64>) = (r.get(4)?, r.get(5)?, r.get(6)?);
            Ok((
                r.get(0)?,
                OperatingPoint {
                    speed_rpm: r.get(1)?,
                    regime: r.get(2)?,
                    torque_nm: r.get(3)?,
                    fractions: match fr {
                        (Some(d), Some(c), Some(f)) => Some([d, c, f]),
                        _ => None,
                    },
                },
            ))
        })
        .collect::<DbResult<_>>()?;
    let mut best: Option<(f64, usize)> = None;
    for (i, (_, p)) in points.iter().enumerate() {
        if let Some(d) = here.distance(p, o)
            && best.is_none_or(|(bd, _)| d < bd)
        {
            best = Some((d, i));
        }
    }
    if let Some((_, i)) = best {
        return Ok(points[i].clone());
    }
    let fr = here.fractions;
    let id = tx.insert_id(
        "INSERT INTO operating_points (scope, scope_key, speed_rpm, regime, torque_nm,
            drive_fraction, coast_fraction, float_fraction, opened_by_recording_id)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)
         RETURNING id",
        vals![
            scope,
            key,
            here.speed_rpm,
            here.regime.as_deref(),
            here.torque_nm,
            fr.map(|f| f[0]),
            fr.map(|f| f[1]),
            fr.map(|f| f[2]),
            rec_id
        ],
    )?;
    Ok((id, here.clone()))
}
