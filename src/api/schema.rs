//! OpenAPI schemas of the fixed-size arrays of the wire format (utoipa drops the length of Rust
//! arrays, so these carry `minItems`/`maxItems` explicitly).

use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Schema, Type};
use utoipa::{PartialSchema, ToSchema};

fn numbers(n: usize, description: &str) -> ArrayBuilder {
    ArrayBuilder::new()
        .items(ObjectBuilder::new().schema_type(Type::Number))
        .min_items(Some(n))
        .max_items(Some(n))
        .description(Some(description))
}

macro_rules! fixed_array_schema {
    ($name:ident, $n:expr, $doc:expr) => {
        #[doc = $doc]
        pub struct $name;

        impl PartialSchema for $name {
            fn schema() -> RefOr<Schema> {
                RefOr::T(Schema::Array(numbers($n, $doc).build()))
            }
        }

        impl ToSchema for $name {}
    };
}

fixed_array_schema!(
    Quaternion,
    4,
    "A quaternion [w, x, y, z] (or [x, y, z, w] with scalar_last)."
);
fixed_array_schema!(Vector3, 3, "A vector [x, y, z].");
fixed_array_schema!(Vector2, 2, "Normalised image coordinates [x, y].");
fixed_array_schema!(
    AxisAngle,
    4,
    "An axis and an angle [ax, ay, az, angle]; the axis may have any non-zero length."
);

/// A row-major 3×3 matrix: three rows of three numbers.
pub struct Matrix3;

impl PartialSchema for Matrix3 {
    fn schema() -> RefOr<Schema> {
        RefOr::T(Schema::Array(
            ArrayBuilder::new()
                .items(numbers(3, "A row of a 3×3 matrix."))
                .min_items(Some(3))
                .max_items(Some(3))
                .description(Some(
                    "A row-major 3×3 matrix [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]].",
                ))
                .build(),
        ))
    }
}

impl ToSchema for Matrix3 {}
