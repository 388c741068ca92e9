//! Accuracy against the truth on noisy rigs: the medians of the six methods over the 30 rigs
//! of `tests/data/handeye.json` (OpenCV 4.14.0's answers reproduced by the OpenCV methods), and
//! Kanatani's proper rotation where Park's formula returns a reflection.

use super::opencv::{OPENCV, fixture, rig_lists, truth};
use super::*;

/// Kanatani's median rotation error may exceed the best of Tsai, Park and Horaud by at most
/// this factor (the acceptance figure).
const MEDIAN_MARGIN: f64 = 1.05;

#[test]
fn kanatanis_median_rotation_error_is_within_five_percent_of_the_best_classical_method() {
    let data = fixture();
    let cases = data["noisy"].as_array().unwrap();
    let mut rotation: Vec<Vec<f64>> = vec![Vec::new(); HandEyeMethod::ALL.len()];
    let mut translation = rotation.clone();
    for case in cases {
        let (grippers, targets) = rig_lists(case);
        let (q, t) = truth(case);
        for (m, method) in HandEyeMethod::ALL.iter().enumerate() {
            let mut problem = HandEyeProblem::new(grippers.slices(), targets.slices());
            problem.method = *method;
            let c = calibrate_hand_eye(&problem).unwrap();
            if *method == HandEyeMethod::Kanatani {
                assert!(c.x.is_proper() && c.unique && c.rank == 3);
            }
            rotation[m].push(rotation_error(&c.x, &q).to_degrees());
            translation[m].push(1e3 * (c.x.translation - t).norm());
        }
    }
    let summary = &data["summary"];
    let mut medians = Vec::new();
    for (m, method) in HandEyeMethod::ALL.iter().enumerate() {
        let (r, t) = (median(&rotation[m]), median(&translation[m]));
        eprintln!(
            "{:>10}: median rotation error {r:.4}°, translation {t:.3} mm",
            method.name()
        );
        // The script's medians: OpenCV's own answers, and numpy's Kanatani fit.
        let expected = &summary[method.name()];
        let er = expected["median_rotation_error_deg"].as_f64().unwrap();
        let et = expected["median_translation_error_mm"].as_f64().unwrap();
        assert!(
            (r - er).abs() < OPENCV && (t - et).abs() < OPENCV,
            "{method:?}"
        );
        medians.push(r);
    }
    let best = medians[1..4].iter().fold(f64::INFINITY, |m, &x| m.min(x));
    assert!(medians[0] <= MEDIAN_MARGIN * best, "{medians:?}");
    let refined = &summary["refined"];
    eprintln!(
        "joint refinement from the Kanatani start (scipy, script): {:.4}°, {:.3} mm",
        refined["median_rotation_error_deg"].as_f64().unwrap(),
        refined["median_translation_error_mm"].as_f64().unwrap()
    );
}

#[test]
fn kanatani_returns_a_rotation_wherever_park_returns_a_reflection() {
    // Four poses 1° apart with 0.5° noise: det K < 0 on about 40 % of such rigs.
    let mut noise = rng(31);
    let (mut reflections, mut rigs) = (0, 0);
    for seed in 0..200 {
        let rig = Rig::random(1000 + seed, 4, 1f64.to_radians()).with_noise(
            &mut noise,
            0.5f64.to_radians(),
            1e-3,
        );
        let kanatani = calibrate_hand_eye(&rig.problem(HandEyeMethod::Kanatani)).unwrap();
        assert!(kanatani.x.is_proper(), "seed {seed}");
        assert!((kanatani.x.rotation.determinant() - 1.0).abs() < 1e-12);
        let Ok(park) = calibrate_hand_eye(&rig.problem(HandEyeMethod::Park)) else {
            continue;
        };
        rigs += 1;
        assert_eq!(
            !park.x.is_proper(),
            kanatani.reflection_corrected,
            "seed {seed}"
        );
        if kanatani.reflection_corrected {
            reflections += 1;
        } else {
            // Without a reflection the two are the same rotation [Park94 = Kanatani94 Thm 1].
            assert!((park.x.rotation - kanatani.x.rotation).amax() < 1e-12);
            assert!((park.x.translation - kanatani.x.translation).amax() < 1e-12);
        }
    }
    assert!(
        reflections > 20 && reflections < rigs,
        "{reflections} of {rigs}"
    );
}
