//! One integration-test binary: the real router on a port-0 listener, one file per resource.

mod helpers;
#[path = "../../src/test_support.rs"]
mod support;

mod binary;
mod budget;
mod convert;
mod covariance;
mod distances;
mod errors;
mod essential;
mod fit;
mod iso_error;
mod mean;
mod openapi;
mod operations;
mod ops;
mod trajectory;
