//! Property-based fuzzing of the request decoders and the geometry entry points: arbitrary
//! bytes and arbitrary JSON never panic, and every answer is a value or a clean 4xx error.

use proptest::prelude::*;
use rotation_service::api::convert::{ConvertRequest, compute_convert};
use rotation_service::api::distances::{DistancesRequest, compute_distances};
use rotation_service::api::pipeline::json::decode as parse_json;
use rotation_service::geometry::rotation::UnitQuat;
use serde_json::{Value, json};

fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>()
            .prop_filter("JSON numbers are finite", |x| x.is_finite())
            .prop_map(|x| json!(x)),
        (-5i64..5).prop_map(|x| json!(x)),
        prop_oneof![
            Just("geodesic"),
            Just("all"),
            Just("ZYX"),
            Just("xyz"),
            Just("cross"),
            Just("euler"),
            Just("quaternion"),
            Just("zxz"),
            Just("")
        ]
        .prop_map(|s| json!(s)),
    ];
    leaf.prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec(
                (
                    prop_oneof![
                        Just("a"),
                        Just("b"),
                        Just("quaternions"),
                        Just("matrices"),
                        Just("rotation_vectors"),
                        Just("axis_angles"),
                        Just("euler"),
                        Just("sequence"),
                        Just("metrics"),
                        Just("pairing"),
                        Just("degrees"),
                        Just("summary"),
                        Just("euler_sequence"),
                        Just("scalar_last"),
                        Just("orthonormalize"),
                        Just("tolerance"),
                        Just("rotations"),
                        Just("to")
                    ],
                    inner
                ),
                0..5
            )
            .prop_map(|kv| Value::Object(kv.into_iter().map(|(k, v)| (k.to_owned(), v)).collect())),
        ]
    })
}

/// Well-formed requests with arbitrary numbers in the right places (finite or huge).
fn rotation_batch() -> impl Strategy<Value = Value> {
    let num = prop_oneof![
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        -2.0..2.0f64,
        Just(0.0),
        Just(1e308),
        Just(-1e-320)
    ];
    let q = prop::collection::vec(num.clone(), 4);
    let v = prop::collection::vec(num.clone(), 3);
    let m = prop::collection::vec(prop::collection::vec(num, 3), 3);
    prop_oneof![
        prop::collection::vec(q.clone(), 1..4).prop_map(|x| json!({"quaternions": x})),
        prop::collection::vec(m.clone(), 1..3).prop_map(|x| json!({"matrices": x})),
        prop::collection::vec(m, 1..3).prop_map(|x| json!({"matrices": x, "orthonormalize": true})),
        prop::collection::vec(v.clone(), 1..4).prop_map(|x| json!({"rotation_vectors": x})),
        prop::collection::vec(q, 1..4).prop_map(|x| json!({"axis_angles": x})),
        prop::collection::vec(v, 1..4).prop_map(|x| json!({"euler": x, "sequence": "ZXZ"})),
    ]
}

fn check_distances(body: &[u8]) {
    if let Ok(req) = parse_json::<DistancesRequest>(body) {
        match compute_distances(req, 10_000) {
            Ok(resp) => {
                let text = serde_json::to_string(&resp).unwrap();
                assert!(!text.contains("null"), "no NaN/inf leaks as null: {text}");
            }
            Err(e) => assert!(e.status.is_client_error()),
        }
    }
}

fn check_convert(body: &[u8]) {
    if let Ok(req) = parse_json::<ConvertRequest>(body) {
        match compute_convert(req, 10_000) {
            Ok(resp) => {
                let text = serde_json::to_string(&resp).unwrap();
                assert!(!text.contains("null"), "{text}");
            }
            Err(e) => assert!(e.status.is_client_error()),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261213), ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_the_decoders(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        check_distances(&bytes);
        check_convert(&bytes);
    }

    #[test]
    fn arbitrary_json_never_panics_the_handlers(v in any_json()) {
        let body = serde_json::to_vec(&v).unwrap();
        check_distances(&body);
        check_convert(&body);
    }

    #[test]
    fn well_formed_requests_with_hostile_numbers_answer_cleanly(
        a in rotation_batch(), b in rotation_batch(), cross in any::<bool>(), deg in any::<bool>()
    ) {
        let body = serde_json::to_vec(&json!({"a": a, "b": b, "metrics": "all", "euler_sequence": "yxz",
            "pairing": if cross { "cross" } else { "elementwise" }, "degrees": deg, "summary": true})).unwrap();
        check_distances(&body);
        let body = serde_json::to_vec(&json!({"rotations": a, "euler_sequence": "XYX", "degrees": deg,
            "to": ["quaternion", "matrix", "rotation_vector", "axis_angle", "euler"]})).unwrap();
        check_convert(&body);
    }

    #[test]
    fn quaternion_constructors_are_total(q in prop::array::uniform4(any::<f64>())) {
        if let Ok(u) = UnitQuat::from_wxyz(q) {
            let n: f64 = u.wxyz().iter().map(|c| c * c).sum();
            prop_assert!((n - 1.0).abs() < 1e-14);
            prop_assert!(u.angle().is_finite());
            prop_assert!(u.to_rotation_vector().iter().all(|c| c.is_finite()));
        }
    }
}
