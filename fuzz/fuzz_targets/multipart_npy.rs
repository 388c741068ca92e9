#![no_main]
//! Multipart NPY decoding of POST /v1 requests: any body (boundary `fuzzbnd`) goes through
//! `parse_multipart` and the decoder into the service's request types (one distances request,
//! or a list of fit problems when `problems` is a key); every failure is a 4xx, and a
//! distances request that decodes is answered, and its answer encodes as an NPZ archive.

use libfuzzer_sys::fuzz_target;
use rotation_service::api::binary::{decode, encode_npz, has_key, parse_multipart};
use rotation_service::api::distances::{DistancesRequest, compute_distances};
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
    if has_key(&parts, "problems") {
        if let Err(e) = decode::<FitList>(&parts, &["problems"]) {
            assert!(e.status.is_client_error(), "decode error not 4xx: {}", e.status);
        }
        return;
    }
    match decode::<DistancesRequest>(&parts, &[]) {
        Ok(request) => match compute_distances(request, 100_000) {
            Ok(answer) => {
                let npz = encode_npz(&answer).expect("an answer encodes as NPZ");
                assert!(npz.starts_with(b"PK"), "not a zip archive");
            }
            Err(e) => assert!(e.status.is_client_error(), "solve error not 4xx: {}", e.status),
        },
        Err(e) => assert!(e.status.is_client_error(), "decode error not 4xx: {}", e.status),
    }
});
