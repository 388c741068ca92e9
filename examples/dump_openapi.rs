//! Prints the OpenAPI document generated from the code: `cargo run --example dump_openapi > openapi/openapi.json`.

fn main() {
    print!("{}", rotation_service::api::openapi_json());
}
