#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo
    )
)]
//! # rotation-service
//!
//! A batched HTTP JSON service for 3D-rotation geometry, implementing
//!
//! - D. Q. Huynh, *Metrics for 3D Rotations: Comparison and Analysis*, J. Math. Imaging Vis.
//!   35 (2009) — the six distance functions Φ1–Φ6, their catalog, conversions and the
//!   iso-error contours of §5.1;
//! - K. Kanatani, *Analysis of 3-D Rotation Fitting*, IEEE TPAMI 16(5) (1994) — weighted rotation
//!   fitting, degenerate rotations and essential-matrix decomposition, and the covariance of a
//!   fitted rotation.
//!
//! [`geometry`] is pure math on nalgebra types; [`api`] is the HTTP layer over it;
//! [`app`] builds the router that the binary serves.

pub mod allocator;
pub mod api;
pub mod config;
pub mod geometry;
pub mod render;
pub mod server;
pub mod telemetry;
#[cfg(test)]
pub(crate) mod test_support;

pub use api::app;
pub use api::state::AppState;
pub use config::Config;
