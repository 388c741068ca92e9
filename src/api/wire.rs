//! Wire forms shared by every operation: fixed-size arrays, the one rotation answer
//! (`{"matrix", "quaternion"}`), the conversions between row-major wire arrays and nalgebra, and
//! the angle unit a request chose.
//!
//! Matrices are row-major arrays of rows on the wire and column-major in nalgebra; these
//! functions are the only place where one becomes the other. Zeros are written without a sign
//! (`−0 + 0 = +0`): a component h = (0, −0, 1) would otherwise read as a sign convention.

use crate::geometry::rotation::UnitQuat;
use nalgebra::{Matrix3, Vector3};
use serde::de::{self, DeserializeSeed, EnumAccess, Unexpected, VariantAccess, Visitor};
use serde::{Deserializer, Serialize};
use std::fmt;
use std::marker::PhantomData;
use utoipa::ToSchema;
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{ObjectBuilder, Schema, Type};

/// A quaternion `[w, x, y, z]` (or `[x, y, z, w]` with `scalar_last`).
pub type Quat4 = [f64; 4];
/// A row-major 3×3 matrix `[[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]`.
pub type Mat3 = [[f64; 3]; 3];
/// A vector `[x, y, z]`.
pub type Vec3 = [f64; 3];

/// A row-major wire matrix as a nalgebra matrix.
pub fn matrix(m: &Mat3) -> Matrix3<f64> {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    Matrix3::new(a, b, c, d, e, f, g, h, i)
}

/// The rows of a 3×3 matrix, zeros unsigned.
pub fn rows(m: &Matrix3<f64>) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)] + 0.0))
}

/// The components of a vector, zeros unsigned.
pub fn components(v: &Vector3<f64>) -> Vec3 {
    [v.x + 0.0, v.y + 0.0, v.z + 0.0]
}

/// The names of the `Option` fields of a request value that are set, in the order given:
/// `present_fields!(batch; quaternions, matrices)` is `vec!["matrices"]` when only
/// `batch.matrices` is `Some`. For the "exactly one of" and "not with" checks of the contract.
macro_rules! present_fields {
    ($value:expr; $($field:ident),+ $(,)?) => {{
        let mut present: Vec<&'static str> = Vec::new();
        $(
            if $value.$field.is_some() {
                present.push(stringify!($field));
            }
        )+
        present
    }};
}
pub(crate) use present_fields;

/// A proper rotation in the two forms every answer gives it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, ToSchema)]
pub struct Rotation {
    /// Row-major rotation matrix (det = +1).
    #[schema(value_type = super::schema::Matrix3)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub matrix: Mat3,
    /// The same rotation as a canonical quaternion `[w, x, y, z]` (w ≥ 0; when w = 0 the first
    /// non-zero of x, y, z positive).
    #[schema(value_type = super::schema::Quaternion)]
    #[serde(serialize_with = "crate::api::binary::as_fixed")]
    pub quaternion: Quat4,
}

impl Rotation {
    /// The matrix and canonical quaternion of a proper rotation matrix.
    pub fn of(m: &Matrix3<f64>) -> Self {
        Self {
            matrix: rows(m),
            quaternion: UnitQuat::from_rotation_matrix(m).canonical(),
        }
    }

    /// The matrix and canonical quaternion of a unit quaternion.
    pub fn of_quat(q: &UnitQuat) -> Self {
        Self {
            matrix: rows(&q.to_matrix()),
            quaternion: q.canonical(),
        }
    }
}

/// The angle unit of a request (`"degrees": true` or not): every angle it carries is read in it
/// and every angle-valued number of its answer is written in it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AngleUnit {
    degrees: bool,
}

impl AngleUnit {
    /// The unit of a request with `"degrees": degrees`.
    pub fn degrees(degrees: bool) -> Self {
        Self { degrees }
    }

    /// Whether angles are in degrees.
    pub fn is_degrees(self) -> bool {
        self.degrees
    }

    /// An angle of the request in radians.
    pub fn to_radians(self, x: f64) -> f64 {
        if self.degrees { x.to_radians() } else { x }
    }

    /// An angle in radians in the request's unit.
    pub fn from_radians(self, x: f64) -> f64 {
        if self.degrees { x.to_degrees() } else { x }
    }

    /// The factor that takes radians into the request's unit (1 or 180/π), for kernels that
    /// scale whole arrays.
    pub fn per_radian(self) -> f64 {
        self.from_radians(1.0)
    }
}

/// A geometry enum of unit variants that the wire carries by name (`"se3"`, `"frames"`,
/// `"tum"`): its values and their names (the geometry's `name()`), for [`wire_enum!`].
pub trait WireEnum: Copy + 'static {
    /// The type's name in serde's messages (`enum AlignmentMethod`).
    const TYPE_NAME: &'static str;
    /// The values, in the document's order.
    const VALUES: &'static [Self];
    /// Their names, at the same indices.
    const NAMES: &'static [&'static str];
}

/// Deserializes a [`WireEnum`] as serde's derive does a unit-variant enum: a variant name (or
/// index) through `deserialize_enum`, the same messages for an unknown one.
///
/// # Errors
/// The deserializer's; an unknown variant.
pub fn deserialize_unit_enum<'de, D: Deserializer<'de>, T: WireEnum>(d: D) -> Result<T, D::Error> {
    d.deserialize_enum(T::TYPE_NAME, T::NAMES, UnitEnum::<T>(PhantomData))
}

/// A string-enum schema: the names, described (for [`WireEnum`]s and the name lists the
/// parsers read, such as the mean methods).
pub fn string_enum_schema<'a>(
    names: impl IntoIterator<Item = &'a str>,
    description: &str,
) -> RefOr<Schema> {
    RefOr::T(Schema::Object(
        ObjectBuilder::new()
            .schema_type(Type::String)
            .enum_values(Some(names))
            .description(Some(description))
            .build(),
    ))
}

/// The string-enum schema of a [`WireEnum`]: its names, described.
pub fn unit_enum_schema<T: WireEnum>(description: &str) -> RefOr<Schema> {
    string_enum_schema(T::NAMES.iter().copied(), description)
}

/// The visitor of the enum, of its variant identifier, and the seed that reads the identifier.
struct UnitEnum<T>(PhantomData<T>);

impl<'de, T: WireEnum> Visitor<'de> for UnitEnum<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "enum {}", T::TYPE_NAME)
    }

    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<T, A::Error> {
        let (value, variant) = data.variant_seed(Variant::<T>(PhantomData))?;
        variant.unit_variant()?;
        Ok(value)
    }
}

struct Variant<T>(PhantomData<T>);

impl<'de, T: WireEnum> DeserializeSeed<'de> for Variant<T> {
    type Value = T;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        d.deserialize_identifier(self)
    }
}

impl<'de, T: WireEnum> Visitor<'de> for Variant<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("variant identifier")
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
        usize::try_from(v)
            .ok()
            .and_then(|i| T::VALUES.get(i).copied())
            .ok_or_else(|| {
                let expected = format!("variant index 0 <= i < {}", T::VALUES.len());
                E::invalid_value(Unexpected::Unsigned(v), &expected.as_str())
            })
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<T, E> {
        T::NAMES
            .iter()
            .position(|name| *name == v)
            .and_then(|i| T::VALUES.get(i).copied())
            .ok_or_else(|| E::unknown_variant(v, T::NAMES))
    }

    fn visit_bytes<E: de::Error>(self, v: &[u8]) -> Result<T, E> {
        self.visit_str(&String::from_utf8_lossy(v))
    }
}

/// Implements [`WireEnum`], `Deserialize` and the OpenAPI schema (named as the type, with
/// `$description`) for a geometry enum with `ALL` and a `const fn name`: the wire spells the
/// geometry's values, with no api copy of the enum to keep in step.
macro_rules! wire_enum {
    ($ty:ident, $description:literal) => {
        impl $crate::api::wire::WireEnum for $ty {
            const TYPE_NAME: &'static str = stringify!($ty);
            const VALUES: &'static [Self] = &$ty::ALL;
            // Constant evaluation over the constant array, indices below its length.
            #[allow(clippy::indexing_slicing)]
            const NAMES: &'static [&'static str] = &{
                let mut names = [""; $ty::ALL.len()];
                let mut i = 0;
                while i < names.len() {
                    names[i] = $ty::ALL[i].name();
                    i += 1;
                }
                names
            };
        }

        impl<'de> serde::Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                $crate::api::wire::deserialize_unit_enum(d)
            }
        }

        impl utoipa::PartialSchema for $ty {
            fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
                $crate::api::wire::unit_enum_schema::<Self>($description)
            }
        }

        impl utoipa::ToSchema for $ty {}
    };
}
pub(crate) use wire_enum;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_matrix_survives_the_round_trip_through_rows_and_loses_only_signed_zeros() {
        let m: Mat3 = [[1.0, -0.0, 2.5], [0.25, -3.0, 0.0], [7.0, 8.0, -9.5]];
        let back = rows(&matrix(&m));
        assert_eq!(back, [[1.0, 0.0, 2.5], [0.25, -3.0, 0.0], [7.0, 8.0, -9.5]]);
        assert!(back[0][1].is_sign_positive());
        // Row-major on the wire: m[0][1] is row 0, column 1.
        assert_eq!(matrix(&m)[(1, 0)], 0.25);
        assert!(components(&Vector3::new(-0.0, 1.0, -2.0))[0].is_sign_positive());
    }

    #[test]
    fn degrees_convert_both_ways_and_radians_pass_through() {
        let deg = AngleUnit::degrees(true);
        assert_eq!(deg.to_radians(180.0), std::f64::consts::PI);
        assert_eq!(deg.from_radians(std::f64::consts::PI), 180.0);
        assert_eq!(deg.per_radian(), 180.0 / std::f64::consts::PI);
        let rad = AngleUnit::default();
        assert_eq!(rad.to_radians(0.3), 0.3);
        assert_eq!(rad.from_radians(0.3), 0.3);
        assert!(!rad.is_degrees() && deg.is_degrees());
    }
}
