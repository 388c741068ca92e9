//! Against glue-factory's per-pair errors and AUC (numpy transcription, fixture) and the exact
//! values of the same inputs (mpmath).

use super::*;

/// The tolerance of every comparison with the fixture, in the unit of the errors.
const TOLERANCE: f64 = 1e-12;

/// The options of one evaluation of the fixture.
fn options_of(ev: &Value) -> RelativePoseOptions {
    let degrees = ev["degrees"].as_bool().unwrap_or(true);
    let mut options = if degrees {
        RelativePoseOptions::degrees()
    } else {
        RelativePoseOptions::radians()
    };
    if let Some(t) = ev.get("thresholds") {
        options.thresholds = numbers(t);
    }
    if ev["translation_sign"].as_str() == Some("signed") {
        options.pair.translation_sign = TranslationSign::Signed;
    }
    if let Some(x) = ev["ignore_reference_translation_below"].as_f64() {
        options.pair.ignore_reference_translation_below = x;
    }
    options.pair.combine = match ev["combine"].as_str() {
        Some("rotation") => Combine::Rotation,
        Some("translation") => Combine::Translation,
        _ => Combine::Max,
    };
    options
}

fn failed_of(ev: &Value) -> Vec<usize> {
    ev["failed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i.as_u64().unwrap() as usize)
        .collect()
}

#[test]
fn every_option_set_gives_glue_factorys_errors_and_summary() {
    let f = fixture();
    let pairs = &f["pairs"];
    let (q, t) = (
        quaternions(&pairs["estimate"]["quaternions"]),
        triples(&pairs["estimate"]["translations"]),
    );
    let (q_gt, t_gt) = (
        quaternions(&pairs["reference"]["quaternions"]),
        triples(&pairs["reference"]["translations"]),
    );
    let exact = &pairs["exact"];
    let exact_rotation = numbers(&exact["rotation_error"]);
    let evaluations = f["evaluations"].as_array().unwrap();
    assert_eq!(evaluations.len(), 10);
    let mut worst_against_glue_factory = 0.0_f64;
    for ev in evaluations {
        let label = ev["label"].as_str().unwrap();
        let options = options_of(ev);
        let failed = failed_of(ev);
        let got = evaluate_relative_poses(
            Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
            poses(PoseSide::Reference, &q_gt, &t_gt),
            &failed,
            &options,
        )
        .unwrap();
        let want = &ev["expected"];
        let scale = options.pair.angle_scale;
        let folded = options.pair.translation_sign == TranslationSign::Folded;
        let exact_translation = numbers_or_infinity(
            &exact[if folded {
                "translation_error_folded"
            } else {
                "translation_error_signed"
            }],
        );
        let ignore = options.pair.ignore_reference_translation_below;
        // per pair, |glue-factory − exact| of each column: its arccos rounding
        let mut arccos = vec![0.0_f64; q.len()];
        for (name, column, want, exact) in [
            (
                "rotation",
                &got.rotation_error,
                numbers_or_infinity(&want["rotation_error"]),
                exact_rotation.iter().map(|e| e * scale).collect::<Vec<_>>(),
            ),
            (
                "translation",
                &got.translation_error,
                numbers_or_infinity(&want["translation_error"]),
                exact_translation
                    .iter()
                    .zip(&t_gt)
                    .map(|(e, g)| {
                        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                        if norm < ignore && e.is_finite() {
                            0.0
                        } else {
                            e * scale
                        }
                    })
                    .collect(),
            ),
        ] {
            for (k, ((g, w), x)) in column.iter().zip(&want).zip(&exact).enumerate() {
                // exact to rounding; glue-factory's values differ from the exact ones by its
                // arccos rounding only
                assert!(
                    close(*g, *x, TOLERANCE),
                    "{label} {name}[{k}]: {g} vs exact {x}"
                );
                let off = if w.is_finite() { (w - x).abs() } else { 0.0 };
                assert!(
                    close(*g, *w, TOLERANCE + off),
                    "{label} {name}[{k}]: {g} vs glue-factory {w}"
                );
                arccos[k] += off;
                if g.is_finite() {
                    worst_against_glue_factory = worst_against_glue_factory.max((g - w).abs());
                }
            }
        }
        let want_error = numbers_or_infinity(&want["error"]);
        for (k, (g, w)) in got.error.iter().zip(&want_error).enumerate() {
            assert!(
                close(*g, *w, TOLERANCE + arccos[k]),
                "{label} error[{k}]: {g} vs {w}"
            );
        }
        assert_eq!(
            got.failed as u64,
            want["failed"].as_u64().unwrap(),
            "{label}"
        );
        // glue-factory's median is one of its errors, with that error's arccos rounding
        let arccos_worst = arccos.iter().copied().fold(0.0, f64::max);
        assert_summary(
            label,
            &got.summary,
            &want["summary"],
            TOLERANCE,
            TOLERANCE + arccos_worst,
        );
    }
    // glue-factory's arccos is off by ~3e-12° on these pairs (written in the fixture): the
    // comparisons above do see its rounding, not a coarser difference.
    let arccos = f["glue_factory_arccos_worst_degrees"]["rotation"]
        .as_f64()
        .unwrap();
    assert!(arccos > 1e-13 && arccos < 1e-11, "{arccos}");
    assert!(
        worst_against_glue_factory < 1e-11,
        "{worst_against_glue_factory}"
    );
}

#[test]
fn summaries_of_given_errors_are_glue_factorys_cal_error_auc_unrounded() {
    let f = fixture();
    let cases = f["summaries"].as_array().unwrap();
    assert_eq!(cases.len(), 10);
    for case in cases {
        let label = case["label"].as_str().unwrap();
        let errors = numbers_or_infinity(&case["errors"]);
        let thresholds = numbers(&case["summary"]["thresholds"]);
        let got = summarize(&errors, &errors, &errors, &thresholds).unwrap();
        assert_summary(label, &got, &case["summary"], TOLERANCE, 0.0);
    }
    // The errors equal to a threshold are excluded: 1 of 6 errors below 5 (the other two 5s
    // are not), AUC (5 − 1 + 1/2)/(6·5) = 0.15.
    let at = &cases[0]["summary"];
    assert_eq!(numbers(&at["accuracy"])[0], 1.0 / 6.0);
    assert!((numbers(&at["auc"])[0] - 0.15).abs() < 1e-15);
}

#[test]
fn tiny_errors_are_exact_where_arccos_gives_zero() {
    let f = fixture();
    let cases = f["tiny"].as_array().unwrap();
    assert_eq!(cases.len(), 24);
    for case in cases {
        let label = case["label"].as_str().unwrap();
        let quat = |k: &str| {
            let c: Vec<f64> = case[k].as_array().unwrap().iter().map(from_bits).collect();
            let q = UnitQuat::from_wxyz(c.clone().try_into().unwrap()).unwrap();
            // the fixture chose fixed points of the normalisation: these very bits are compared
            assert_eq!(q.wxyz().to_vec(), c, "{label} {k}");
            q
        };
        let vector = |k: &str| -> [f64; 3] {
            let c: Vec<f64> = case[k].as_array().unwrap().iter().map(from_bits).collect();
            c.try_into().unwrap()
        };
        let (q, q_gt, t, t_gt) = ([quat("q")], [quat("q_gt")], [vector("t")], [vector("t_gt")]);
        for (sign, key) in [
            (TranslationSign::Folded, "exact_translation_error_folded"),
            (TranslationSign::Signed, "exact_translation_error_signed"),
        ] {
            let mut options = RelativePoseOptions::radians();
            options.pair.translation_sign = sign;
            let got = evaluate_relative_poses(
                Estimate::Poses(poses(PoseSide::Estimate, &q, &t)),
                poses(PoseSide::Reference, &q_gt, &t_gt),
                &[],
                &options,
            )
            .unwrap();
            let rel = |g: f64, w: f64| ((g - w) / w).abs();
            let r = case["exact_rotation_error"].as_f64().unwrap();
            let tr = case[key].as_f64().unwrap();
            assert!(
                rel(got.rotation_error[0], r) < 1e-12,
                "{label}: {} vs {r}",
                got.rotation_error[0]
            );
            assert!(
                rel(got.translation_error[0], tr) < 1e-12,
                "{label} {key}: {} vs {tr}",
                got.translation_error[0]
            );
            assert_eq!(
                got.error[0],
                got.rotation_error[0].max(got.translation_error[0])
            );
        }
        // glue-factory's arccos has no digit of these: 0, or arccos(1 − ε) ≈ 1.5e-8 or more,
        // off by more than the error itself
        let exact_t = case["exact_translation_error_folded"].as_f64().unwrap();
        for (name, gf, exact) in [
            (
                "rotation",
                case["glue_factory_rotation_error"].as_f64().unwrap(),
                case["exact_rotation_error"].as_f64().unwrap(),
            ),
            (
                "translation",
                case["glue_factory_translation_error"].as_f64().unwrap(),
                exact_t,
            ),
        ] {
            assert!(
                (gf - exact).abs() > 0.9 * exact,
                "{label} {name}: glue-factory {gf}"
            );
        }
    }
}
