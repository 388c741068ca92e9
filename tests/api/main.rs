//! One integration-test binary: the real router on a port-0 listener, one file per resource.

mod helpers;

mod convert;
mod distances;
mod errors;
mod essential;
mod fit;
mod openapi;
mod operations;
