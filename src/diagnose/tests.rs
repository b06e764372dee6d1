//! Unit tests of the comparator's private parts.

use super::observability::LooSegment;
use super::observability::combined_loo;
use super::observability::likelihood_scale;
use super::observability::wilson_lower;
use super::posterior::PosteriorCdf;
use super::posterior::quantile_mm;
use crate::model::wear::WearClass;

#[test]
fn posterior_quantiles_interpolate_between_levels() {
    let grid = [0.01, 0.02, 0.04, 0.08];
    // All mass on 0.02: median there, the tent reaches the neighbours 0.01 and 0.04.
    let post = [0.0, 1.0, 0.0, 0.0];
    assert!((quantile_mm(&grid, &post, 0.5) - 0.02).abs() < 1e-4);
    let (lo, hi) = (
        quantile_mm(&grid, &post, 0.05),
        quantile_mm(&grid, &post, 0.95),
    );
    assert!(lo > 0.01 && lo < 0.013, "{lo}");
    assert!(hi > 0.03 && hi < 0.04, "{hi}");
    // Symmetric in log b: the 5 % and 95 % points are mirror images about 0.02.
    assert!(((lo / 0.02).ln() + (hi / 0.02).ln()).abs() < 1e-3);
    // Equal mass on two levels: the median lies between them.
    let m = quantile_mm(&grid, &[0.0, 0.5, 0.5, 0.0], 0.5);
    assert!((m - (0.02f64 * 0.04).sqrt()).abs() < 1e-4, "{m}");
    // Class masses come from the same interpolated density: a level next to a threshold
    // lends part of its mass to the neighbouring class.
    let pc = PosteriorCdf::new(&grid, &[0.0, 0.0, 1.0, 0.0]);
    let m = pc.class_mass(0.05, 0.3);
    // Tent over [0.02, 0.08] in log b; 0.05 sits 32 % up its right half: 0.5 + 0.5·(1 − 0.68²).
    assert!((m[0] - 0.77).abs() < 0.01 && m[2] == 0.0, "{m:?}");
    assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    let far = PosteriorCdf::new(&grid, &[1.0, 0.0, 0.0, 0.0]).class_mass(0.05, 0.3);
    assert!((far[0] - 1.0).abs() < 1e-9, "{far:?}");
    // Wilson: 12 of 12 vouches for 0.88, 11 of 12 only for 0.76.
    assert!((wilson_lower(12, 12) - 0.880).abs() < 0.005);
    assert!((wilson_lower(11, 12) - 0.758).abs() < 0.005);
    // Quantiles never leave the grid.
    assert!(quantile_mm(&grid, &[1.0, 0.0, 0.0, 0.0], 0.0001) >= 0.01);
    assert!(quantile_mm(&grid, &[0.0, 0.0, 0.0, 1.0], 0.9999) <= 0.08);
}

/// Left-out comparisons of a one-feature model whose likelihood is exact: level g has mean g
/// (unit spread), a signature of level g_true is g_true + N(0, 1), its log-likelihood at g is
/// −½ (x − g)² × `overconfidence`.
fn gaussian_loo(overconfidence: f64, draws: usize) -> LooSegment {
    let mut state = 0x2545_F491_4F6C_DD1D_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let ll = (0..draws)
        .map(|_| {
            (0..9)
                .map(|g_true| {
                    // Box–Muller.
                    let z =
                        (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
                    let x = g_true as f64 + z;
                    (0..9)
                        .map(|g| -0.5 * (x - g as f64).powi(2) * overconfidence)
                        .collect()
                })
                .collect()
        })
        .collect();
    LooSegment {
        ll,
        temperature: 1.0,
    }
}

#[test]
fn likelihood_scale_recovers_how_overconfident_a_likelihood_is() {
    let classes: Vec<WearClass> = (0..9).map(|g| WearClass::ALL[g / 3]).collect();
    // The exact likelihood needs no flattening: the best scale is 1 (the grid's first step
    // is 10^(1/20) = 1.12).
    let exact = likelihood_scale(&combined_loo(&[&gaussian_loo(1.0, 400)]), &classes);
    assert!(exact < 1.2, "{exact}");
    // Ten times too sharp: the scale finds the factor to within the sampling of 400 draws.
    let sharp = likelihood_scale(&combined_loo(&[&gaussian_loo(10.0, 400)]), &classes);
    assert!((sharp / 10.0 - 1.0).abs() < 0.3, "{sharp}");
    // The same evidence counted twice (two segments that repeat each other) is twice as
    // sharp again: the scale doubles, so repeating a segment cannot buy confidence.
    let a = gaussian_loo(10.0, 400);
    let both = likelihood_scale(&combined_loo(&[&a, &a]), &classes);
    assert!((both / sharp - 2.0).abs() < 0.15, "{both} vs {sharp}");
    eprintln!("likelihood scales: exact {exact:.3}, 10× sharp {sharp:.2}, doubled {both:.2}");
}

#[test]
fn code_version_is_derived_from_the_schema_constants_and_crate_version() {
    use super::CODE_VERSION;
    let text = CODE_VERSION.inputs();
    assert!(text.starts_with(&format!("axlediag {}\n", env!("CARGO_PKG_VERSION"))));
    // The vector's names in order, the comparator's spelling.
    let vector = text
        .lines()
        .find_map(|l| l.strip_prefix("vector="))
        .expect("the schema line");
    let names: Vec<&str> = vector.split(' ').collect();
    assert_eq!(names.first(), Some(&"kurtosis"));
    assert!(
        names.contains(&"crest") && names.contains(&"wp3_band7"),
        "{vector}"
    );
    assert_eq!(names.len(), super::vector_schema().len());
    for c in [
        "WAVELET=Db4",
        "WAVELET_LEVEL=3",
        "ENVELOPE_SAMPLES_PER_REV=64",
        "MOMENT_CHUNK=2048",
        "ORDER_FLOOR=0.01",
        "PHASE_EXTRAS=16",
    ] {
        assert!(text.lines().any(|l| l == c), "{c} in\n{text}");
    }
    // Stable within a process; what the cache files and keys carry.
    assert_eq!(CODE_VERSION.get(), CODE_VERSION.get());
    assert_eq!(CODE_VERSION.to_string(), CODE_VERSION.get().to_string());
}
