//! Pure geometry on nalgebra types: no serde, no HTTP, no logging.
//!
//! | module | what | source |
//! |---|---|---|
//! | [`rotation`] | checked constructors, conversions, log/exp | Huynh 2009 §2, App. A |
//! | [`euler`] | the twelve axis sequences, canonical domains, Φ1 | Huynh 2009 §3.2, scipy |
//! | [`distance`] | Φ1–Φ6 and their catalog | Huynh 2009 §3–4, Table 1 |
//! | [`fastmath`] | branch-free atan2 and AVX2 dispatch for the batch kernels | Cephes |
//! | [`fit`] | weighted rotation fitting by SVD, polar decomposition, quaternions | Kanatani 1994 §II |
//! | [`essential`] | essential-matrix decomposition G = h × R, the twisted pair | Kanatani 1994 §III–IV |
//! | [`covariance`] | covariance of a rotation fitted to three vectors | Kanatani 1994 §V |
//! | [`handeye`] | hand-eye calibration AX = XB (Kanatani's axis fit, OpenCV's five methods) and AX = ZB | Kanatani 1994 §II, OpenCV 4.14 |
//! | [`contour`] | iso-error grids of Φ6 and their contour lines | Huynh 2009 §5.1 |
//! | [`mean`] | chordal and geodesic means and medians, uniqueness, spread | Markley 2007, Hartley 2013 |
//! | [`trajectory`] | poses, association, alignment, APE/RPE, TUM/KITTI/EuRoC text | evo 1.38, Umeyama 1991, Kanatani 1994 §II |
//! | [`relative_pose`] | two-view pose errors, AUC and accuracy at thresholds, poses of essential matrices | glue-factory, Kanatani 1994 §IV |
//! | [`linalg`] | 3×3 SVD, symmetric eigensolver, power-of-two scaling, covariance check | Hestenes 1958, Rutishauser 1966 |
//! | [`location`] | where in its input a geometry error lies | — |

/// Defines the error of a string that names none of a closed set: a newtype over the string
/// given, displayed as `<what> "<given>": <expected>`, and a `std::error::Error`.
macro_rules! unknown_name_error {
    ($(#[$attr:meta])* $vis:vis struct $name:ident($fvis:vis String), $what:literal, $expected:literal) => {
        $(#[$attr])*
        #[derive(Debug, Clone, PartialEq, Eq)]
        $vis struct $name($fvis String);

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, concat!($what, " {:?}: ", $expected), self.0)
            }
        }

        impl std::error::Error for $name {}
    };
}

pub mod contour;
pub mod covariance;
pub mod distance;
pub mod essential;
pub mod euler;
pub mod fastmath;
pub mod fit;
pub mod handeye;
pub mod linalg;
pub mod location;
pub mod mean;
pub mod relative_pose;
pub mod rotation;
pub(crate) mod simd;
#[cfg(test)]
pub(crate) mod testing;
pub mod trajectory;
