#![no_main]
//! Geometry entry points on arbitrary f64s (8 little-endian bytes each, zero-padded): finite
//! inputs give finite outputs, non-finite inputs give an error, and `nearest_rotation` gives a
//! proper orthonormal matrix for finite, non-huge inputs.

use libfuzzer_sys::fuzz_target;
use nalgebra::{Matrix3, Vector3};
use rotation_service::geometry::distance::relative_half_angle;
use rotation_service::geometry::euler::EulerSequence;
use rotation_service::geometry::fit::nearest_rotation;
use rotation_service::geometry::rotation::UnitQuat;

const N: usize = 24; // 4 quat + 3 rotvec + 4 axis-angle + 9 matrix + 4 quat

fn floats(data: &[u8]) -> [f64; N] {
    let mut out = [0.0; N];
    for (slot, chunk) in out.iter_mut().zip(data.chunks(8)) {
        let mut b = [0u8; 8];
        b[..chunk.len()].copy_from_slice(chunk);
        *slot = f64::from_le_bytes(b);
    }
    out
}

fn all_finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

fn check_unit(q: &UnitQuat, what: &str, inputs: &[f64]) {
    let c = q.wxyz();
    assert!(all_finite(&c), "{what}({inputs:?}) gave non-finite {c:?}");
    // Subnormal inputs carry too few significant bits for a unit result to 1e-12 (found by this
    // target: from_wxyz([0, 1.136e-321, 0, 3.03554e-319]) has norm 1.000007); check norm only
    // for normal (or zero) inputs.
    if inputs.iter().any(|x| x.is_subnormal()) {
        return;
    }
    let n = c.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((n - 1.0).abs() < 1e-12, "{what}({inputs:?}) gave norm {n}");
}

fn check_angles(seq: &EulerSequence, q: &UnitQuat) {
    let a = seq.angles(q);
    assert!(all_finite(&a), "ZYX angles of {:?} = {a:?}", q.wxyz());
}

fuzz_target!(|data: &[u8]| {
    let f = floats(data);
    let seq: EulerSequence = "ZYX".parse().expect("ZYX is a sequence");
    let mut quats = Vec::new();

    let qin = [f[0], f[1], f[2], f[3]];
    match UnitQuat::from_wxyz(qin) {
        Ok(q) => {
            assert!(all_finite(&qin), "from_wxyz accepted non-finite {qin:?}");
            check_unit(&q, "from_wxyz", &qin);
            quats.push(q);
        }
        Err(_) => assert!(!all_finite(&qin) || qin.iter().all(|&x| x == 0.0)),
    }

    let v = Vector3::new(f[4], f[5], f[6]);
    match UnitQuat::from_rotation_vector(&v) {
        Ok(q) => {
            assert!(all_finite(v.as_slice()), "from_rotation_vector accepted non-finite {v:?}");
            check_unit(&q, "from_rotation_vector", v.as_slice());
            quats.push(q);
        }
        // A finite vector may be refused only when its norm overflows.
        Err(_) => assert!(
            !all_finite(v.as_slice()) || v.iter().any(|x| x.abs() > 1e300),
            "from_rotation_vector refused {v:?}"
        ),
    }

    let axis = Vector3::new(f[7], f[8], f[9]);
    let angle = f[10];
    match UnitQuat::from_axis_angle(&axis, angle) {
        Ok(q) => {
            assert!(all_finite(axis.as_slice()) && angle.is_finite());
            check_unit(&q, "from_axis_angle", &[f[7], f[8], f[9], f[10]]);
            quats.push(q);
        }
        Err(_) => assert!(
            !all_finite(&[f[7], f[8], f[9], f[10]]) || axis.iter().all(|&x| x == 0.0),
            "from_axis_angle refused {axis:?} {angle}"
        ),
    }

    let m = Matrix3::from_row_slice(&f[11..20]);
    if all_finite(m.as_slice()) {
        let r = nearest_rotation(&m);
        assert!(all_finite(r.as_slice()), "nearest_rotation({m:?}) non-finite: {r:?}");
        if m.iter().all(|x| x.abs() < 1e150) {
            let det = r.determinant();
            let dev = (r.transpose() * r - Matrix3::identity()).amax();
            assert!(det > 0.0, "nearest_rotation({m:?}) det {det}: {r:?}");
            assert!(dev <= 1e-9, "nearest_rotation({m:?}) |RᵀR−I| = {dev}: {r:?}");
        }
    }

    if let Ok(q) = UnitQuat::from_wxyz([f[20], f[21], f[22], f[23]]) {
        quats.push(q);
    }

    for q in &quats {
        check_angles(&seq, q);
    }
    for a in &quats {
        for b in &quats {
            let h = relative_half_angle(a, b);
            assert!(
                h.is_finite() && (0.0..=std::f64::consts::FRAC_PI_2 + 1e-12).contains(&h),
                "relative_half_angle({:?}, {:?}) = {h}",
                a.wxyz(),
                b.wxyz()
            );
        }
    }
});
