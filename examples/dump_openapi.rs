//! Prints the OpenAPI document the service serves, for `openapi/openapi.json`:
//!
//! ```text
//! cargo run --example dump_openapi > openapi/openapi.json
//! ```

fn main() {
    print!("{}", rotation_service::api::openapi_json());
}
