//! One integration-test binary: the real router on a port-0 listener, one file per resource.

mod helpers;

mod convert;
mod covariance;
mod distances;
mod errors;
mod essential;
mod fit;
mod iso_error;
mod openapi;
mod operations;
mod ops;
