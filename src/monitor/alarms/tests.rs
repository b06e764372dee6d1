use super::*;

#[test]
fn median_of_odd_and_even_counts_skips_non_finite_values() {
    assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
    assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
    assert_eq!(median(&[f64::NAN, 5.0, 1.0, f64::INFINITY]), Some(3.0));
    assert_eq!(median(&[7.0]), Some(7.0));
    assert_eq!(median(&[f64::NAN]), None);
    // Against a sort, on values with ties.
    let v: Vec<f64> = (0..101).map(|i| f64::from((i * 37) % 17)).collect();
    let mut s = v.clone();
    s.sort_by(f64::total_cmp);
    assert_eq!(median(&v), Some(s[50]));
    let mut t = v[..100].to_vec();
    t.sort_by(f64::total_cmp);
    assert_eq!(median(&v[..100]), Some(0.5 * (t[49] + t[50])));
}

#[test]
fn robust_limit_ignores_one_outlier_in_the_baseline() {
    let clean = [1.0, 1.1, 0.9, 1.05, 0.95, 1.0];
    let mut dirty = clean;
    dirty[2] = 50.0;
    let a = robust_limit(&clean, 3.5, 0.0).unwrap();
    let b = robust_limit(&dirty, 3.5, 0.0).unwrap();
    assert!((a.median - 1.0).abs() < 1e-12);
    // One wild value moves the median and MAD by a step of the sorted data, not by 49.
    assert!(b.limit < 1.5, "limit {}", b.limit);
    // Mean + 3.5 σ would be pulled far up by the outlier.
    let mean = dirty.iter().sum::<f64>() / 6.0;
    let sd = (dirty.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
    assert!(mean + 3.5 * sd > 50.0);
}

#[test]
fn mad_floor_keeps_a_constant_baseline_from_alarming_on_rounding() {
    let l = robust_limit(&[2.0; 6], 3.5, 0.01).unwrap();
    assert!((l.limit - (2.0 + 3.5 * 0.02)).abs() < 1e-12);
}

#[test]
fn a_line_over_a_flat_floor_is_found_at_its_order() {
    let order: Vec<f64> = (0..2000).map(|i| i as f64 * 0.01).collect();
    let mut amp = vec![0.01; 2000];
    for (i, a) in amp.iter_mut().enumerate() {
        *a *= 1.0 + 0.3 * ((i * 7919) % 13) as f64 / 13.0;
    }
    amp[900] = 1.0; // order 9
    amp[477] = 0.05; // order 4.77, only ~4× the floor: not prominent
    let lines = find_order_lines(&order, &amp, 19.0, &OrderLineOptions::default());
    assert_eq!(lines.len(), 1);
    assert!((lines[0].order - 9.0).abs() < 1e-12);
}

#[test]
fn alarm_text_names_each_channel_once() {
    let lines = ["acc_a", "acc_b", "acc_a", "acc_b", "acc_c"];
    assert_eq!(once_each(lines.into_iter()), ["acc_a", "acc_b", "acc_c"]);
}

#[test]
fn lines_are_named_by_their_family_and_others_are_not() {
    let kin = Kinematics::paper(); // Z1 = 9, Z2 = 43: gear shaft at order 0.2093
    let fam = |o: f64| line_family(o, &kin, 0.05).map(|f| f.label());
    assert_eq!(fam(18.0).as_deref(), Some("mesh 2×"));
    assert_eq!(fam(18.03).as_deref(), Some("mesh 2×"));
    assert_eq!(fam(4.5).as_deref(), Some("half mesh 0.5×"));
    assert_eq!(fam(13.5).as_deref(), Some("half mesh 1.5×"));
    assert_eq!(fam(2.0).as_deref(), Some("pinion shaft 2×"));
    assert_eq!(fam(9.0 / 43.0).as_deref(), Some("gear shaft 1×"));
    assert_eq!(fam(7.0).as_deref(), Some("mesh 1× −2 pinion"));
    assert_eq!(fam(30.0).as_deref(), Some("mesh 3× +3 pinion"));
    assert_eq!(
        fam(18.0 + 2.0 * 9.0 / 43.0).as_deref(),
        Some("mesh 2× +2 gear")
    );
    // Not a family: a 4th shaft harmonic far from any mesh, a 4th sideband, a stray order.
    for o in [4.0, 5.0, 13.0, 22.0, 14.25] {
        assert_eq!(fam(o), None, "order {o}");
    }
    // Without Z2, no gear-shaft family.
    let no_gear = Kinematics {
        z_gear: None,
        ..kin
    };
    assert_eq!(line_family(9.0 / 43.0, &no_gear, 0.05), None);
    assert_eq!(line_family(9.0 + 9.0 / 43.0, &no_gear, 0.05), None);
}

#[test]
fn operating_points_match_within_their_bands() {
    let at = |s: f64, r: Option<&str>, t: Option<f64>, f: Option<[f64; 3]>| OperatingPoint {
        speed_rpm: s,
        regime: r.map(str::to_string),
        torque_nm: t,
        fractions: f,
    };
    let o = OperatingPointOptions::default();
    let p = at(2304.0, Some("drive"), Some(153.0), Some([1.0, 0.0, 0.0]));
    assert_eq!(p.distance(&p, &o), Some(0.0));
    assert!(
        at(2500.0, Some("drive"), Some(153.0), None)
            .distance(&p, &o)
            .is_some()
    );
    assert!(
        at(2550.0, Some("drive"), Some(153.0), None)
            .distance(&p, &o)
            .is_none()
    );
    assert!(
        at(2304.0, Some("drive"), Some(166.0), None)
            .distance(&p, &o)
            .is_some()
    );
    assert!(
        at(2304.0, Some("drive"), Some(170.0), None)
            .distance(&p, &o)
            .is_none()
    );
    assert!(
        at(2304.0, Some("coast"), Some(153.0), None)
            .distance(&p, &o)
            .is_none()
    );
    assert!(at(2304.0, None, None, None).distance(&p, &o).is_none());
    // Float: the 5 N·m floor of the torque band.
    let f = at(2304.0, Some("float"), Some(0.5), None);
    assert!(
        at(2304.0, Some("float"), Some(-4.0), None)
            .distance(&f, &o)
            .is_some()
    );
    // A mixed cycle: the same fractions, within 0.1.
    let dcf = at(2304.0, Some("mixed"), Some(30.6), Some([0.34, 0.34, 0.32]));
    let df = at(2304.0, Some("mixed"), Some(30.6), Some([0.5, 0.0, 0.5]));
    assert!(df.distance(&dcf, &o).is_none());
    // No torque on either side: speed alone.
    let bare = at(1785.0, None, None, None);
    assert!(at(1790.0, None, None, None).distance(&bare, &o).is_some());
    assert_eq!(
        dcf.label(),
        "2304 rpm, mixed cycle (drive 34 %, coast 34 %, float 32 %), mean 30.6 N·m"
    );
    assert_eq!(bare.label(), "1785 rpm, no torque");
}

#[test]
fn mad_bias_factor_follows_the_table_then_n_over_n_minus_0_8() {
    assert_eq!(mad_bias_factor(6), 1.189);
    assert!((mad_bias_factor(20) - 20.0 / 19.2).abs() < 1e-12);
    assert!(mad_bias_factor(1000) < 1.001);
}

#[test]
fn a_limit_is_learned_on_the_logarithm_with_the_spread_pooled_over_channels() {
    let v = [1.0, 1.1, 0.9, 1.05, 0.95, 1.0];
    let own = indicator_limit(&v, None, 3.5, 0.01, true).unwrap();
    assert!(own.log);
    assert!((own.median - 1.0).abs() < 1e-12);
    // A multiplicative limit: median · exp(k_n · s).
    let k_n = 3.5 * (1.0 + std::f64::consts::PI / 12.0).sqrt();
    assert!((own.limit - (k_n * own.mad_scaled).exp()).abs() < 1e-12);
    // A channel whose own baseline happens to be tight gets the spread of its siblings.
    let tight = [1.0, 1.001, 0.999, 1.0, 1.0005, 0.9995];
    let pooled: Vec<f64> = v.iter().map(|x: &f64| x.ln().abs()).collect();
    let alone = indicator_limit(&tight, None, 3.5, 0.01, true).unwrap();
    let shared = indicator_limit(&tight, Some(&pooled), 3.5, 0.01, true).unwrap();
    assert!(shared.limit > alone.limit);
    assert!((alone.mad_scaled - 0.01).abs() < 1e-12, "floored at 1 %");
    // The SPL (dB) stays linear, and so does anything with a value ≤ 0.
    assert!(
        !indicator_limit(&[80.0, 81.0, 79.5], None, 3.5, 0.01, false)
            .unwrap()
            .log
    );
    assert!(
        !indicator_limit(&[0.0, 1.0, 2.0], None, 3.5, 0.01, true)
            .unwrap()
            .log
    );
}

#[test]
fn indicator_families_group_the_limits_of_one_alarm() {
    assert_eq!(
        indicator_family("kurtosis"),
        indicator_family("crest_factor")
    );
    assert_eq!(indicator_family("mesh_1x"), indicator_family("mesh_2x"));
    assert_ne!(indicator_family("rms"), indicator_family("spl_db"));
    assert_eq!(indicator_family("other"), "other");
}

#[test]
fn class_ranks_order_light_moderate_severe() {
    assert!(class_rank("light") < class_rank("moderate"));
    assert!(class_rank("moderate") < class_rank("severe"));
    assert_eq!(class_rank("unknown"), None);
}
