#![no_main]
//! Multipart NPY decoding of POST /v1 requests: any body (boundary `fuzzbnd`) goes through
//! `parse_multipart` and the overlay decoder into the service's request types (one distances
//! request, or a list of fit problems when `problems` is a key) and into a `Value`; every
//! failure is a 4xx, and whatever decodes into a `Value` encodes as an NPZ archive.

use libfuzzer_sys::fuzz_target;
use rotation_service::api::binary::{decode, encode_npz, has_key, parse_multipart};
use rotation_service::api::distances::DistancesRequest;
use rotation_service::api::fit::FitList;

const CONTENT_TYPE: &str = "multipart/form-data; boundary=fuzzbnd";

fuzz_target!(|data: &[u8]| {
    let parts = match parse_multipart(bytes::Bytes::copy_from_slice(data), CONTENT_TYPE) {
        Ok(p) => p,
        Err(e) => {
            assert!(
                e.status.is_client_error(),
                "parse error not 4xx: {}",
                e.status
            );
            return;
        }
    };
    let typed = if has_key(&parts, "problems") {
        decode::<FitList>(&parts, &["problems"]).map(|_| ())
    } else {
        decode::<DistancesRequest>(&parts, &[]).map(|_| ())
    };
    if let Err(e) = typed {
        assert!(
            e.status.is_client_error(),
            "decode error not 4xx: {}",
            e.status
        );
    }
    match decode::<serde_json::Value>(&parts, &["problems", "frames"]) {
        Ok(v) => {
            let npz = encode_npz(&v).expect("a decoded request encodes as NPZ");
            assert!(npz.starts_with(b"PK"), "not a zip archive");
        }
        Err(e) => assert!(
            e.status.is_client_error(),
            "decode error not 4xx: {}",
            e.status
        ),
    }
});
