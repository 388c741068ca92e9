//! Unit vectors perpendicular to a given one, and the canonical sign of an axis (its
//! largest-magnitude component positive), chosen deterministically so that results do not
//! depend on the sign conventions of a decomposition.

use nalgebra::Vector3;

/// A unit vector orthogonal to the unit vector `a`, chosen deterministically (and the same for
/// −a up to sign): a × e_k for the coordinate axis e_k least aligned with a (the first such axis
/// on a tie), written out so that no product with a zero coordinate is formed.
///
/// ```text
/// k = argminₖ |aₖ|:   a × e_x = (0, a_z, −a_y),  a × e_y = (−a_z, 0, a_x),  a × e_z = (a_y, −a_x, 0)
/// ```
///
/// For a unit `a`, ‖a × e_k‖² = 1 − a_k² ≥ 2/3. A zero or non-finite `a` gives e_x.
pub fn any_perpendicular(a: &Vector3<f64>) -> Vector3<f64> {
    let (x, y, z) = (a.x.abs(), a.y.abs(), a.z.abs());
    let w = if x <= y && x <= z {
        Vector3::new(0.0, a.z, -a.y)
    } else if y <= z {
        Vector3::new(-a.z, 0.0, a.x)
    } else {
        Vector3::new(a.y, -a.x, 0.0)
    };
    let norm = w.norm();
    if norm > 0.0 { w / norm } else { Vector3::x() }
}

/// `w` normalised, or [`any_perpendicular`] to the unit vector `a` when `w` vanishes (or its
/// norm is not finite).
pub(crate) fn unit_or_perpendicular(w: &Vector3<f64>, a: &Vector3<f64>) -> Vector3<f64> {
    let norm = w.norm();
    if norm > 0.0 && norm.is_finite() {
        w / norm
    } else {
        any_perpendicular(a)
    }
}

/// The unit vector along the part of `x` orthogonal to the unit vector `a`; any unit vector
/// orthogonal to `a` when that part vanishes.
pub(crate) fn unit_orthogonal_part(x: &Vector3<f64>, a: &Vector3<f64>) -> Vector3<f64> {
    unit_or_perpendicular(&(x - a * a.dot(x)), a)
}

/// ±`n` with its largest-magnitude component positive (the first such component on a tie), the
/// sign convention of every axis the geometry reports.
pub fn canonical_sign(n: &Vector3<f64>) -> Vector3<f64> {
    let mut largest = n.x;
    for v in [n.y, n.z] {
        if v.abs() > largest.abs() {
            largest = v;
        }
    }
    if largest < 0.0 { -n } else { *n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::testing::{random_unit, rng};

    #[test]
    fn any_perpendicular_is_a_unit_vector_orthogonal_to_its_input_and_odd_in_it() {
        let mut rng = rng(41);
        let mut inputs: Vec<Vector3<f64>> = (0..5000).map(|_| random_unit(&mut rng)).collect();
        inputs.extend([Vector3::x(), -Vector3::y(), Vector3::z()]);
        inputs.push(Vector3::new(1.0, 1.0, 1.0).normalize());
        for a in inputs {
            let p = any_perpendicular(&a);
            assert!((p.norm() - 1.0).abs() < 2.0 * f64::EPSILON, "{a}");
            assert!(p.dot(&a).abs() < 2.0 * f64::EPSILON, "{a}");
            assert_eq!(any_perpendicular(&-a), -p);
        }
        assert_eq!(any_perpendicular(&Vector3::zeros()), Vector3::x());
    }

    #[test]
    fn the_canonical_sign_makes_the_first_largest_component_positive() {
        let cases = [
            (Vector3::new(0.1, -0.9, 0.3), Vector3::new(-0.1, 0.9, -0.3)),
            (Vector3::new(0.5, -0.5, 0.1), Vector3::new(0.5, -0.5, 0.1)),
            (Vector3::new(-0.5, 0.5, 0.1), Vector3::new(0.5, -0.5, -0.1)),
            (Vector3::new(0.0, 0.0, -2.0), Vector3::new(-0.0, -0.0, 2.0)),
        ];
        for (n, expected) in cases {
            assert_eq!(canonical_sign(&n), expected);
            assert_eq!(canonical_sign(&-n), expected);
        }
    }

    #[test]
    fn the_orthogonal_part_is_normalised_or_replaced_by_a_perpendicular() {
        let a = Vector3::new(0.0, 0.6, 0.8);
        let x = Vector3::new(1.0, 0.6, 0.8);
        assert!((unit_orthogonal_part(&x, &a) - Vector3::x()).amax() < 1e-15);
        let z = Vector3::z();
        assert_eq!(unit_orthogonal_part(&(z * 3.0), &z), any_perpendicular(&z));
        assert_eq!(
            unit_or_perpendicular(&Vector3::zeros(), &a),
            any_perpendicular(&a)
        );
        let huge = Vector3::new(f64::MAX, f64::MAX, 0.0);
        assert_eq!(unit_or_perpendicular(&huge, &a), any_perpendicular(&a));
    }
}
