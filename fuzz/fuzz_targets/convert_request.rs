#![no_main]
//! Request decoder + handler core of POST /v1/rotations/convert: any bytes either give a 4xx or a
//! response that serialises to JSON without `null` (a NaN/inf would serialise as null).

use libfuzzer_sys::fuzz_target;
use rotation_service::api::convert::{ConvertRequest, compute_convert};
use rotation_service::api::pipeline::json::decode as parse_json;

fuzz_target!(|data: &[u8]| {
    let req = match parse_json::<ConvertRequest>(data) {
        Ok(r) => r,
        Err(e) => {
            assert!(e.status.is_client_error(), "parse error not 4xx: {}", e.status);
            return;
        }
    };
    match compute_convert(req, 10_000) {
        Ok(resp) => {
            let s = serde_json::to_string(&resp).expect("response serialises");
            assert!(!s.contains("null"), "null (NaN/inf?) in response: {s}");
        }
        Err(e) => assert!(e.status.is_client_error(), "compute error not 4xx: {}", e.status),
    }
});
