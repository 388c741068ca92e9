//! The `serde::Serializer` that turns an answer into [`Sink`] events.

use super::{Leaf, NpzError, Sink};
use serde::Serialize;
use serde::ser::{self, Impossible};

/// A `serde::Serializer` that turns a value into [`Sink`] events, as `serde_json` would write
/// it (externally tagged enums, unit variants as strings, `None` as null).
pub(super) struct Walk<'s, S> {
    pub(super) sink: &'s mut S,
    /// Inside a [`super::Column`]: its two fields, the shape and the numbers.
    column: ColumnState,
}

/// Where the walk is in a [`super::Column`]'s fields.
#[derive(Debug, Clone, PartialEq, Eq)]
enum ColumnState {
    Outside,
    Shape,
    Values(Vec<usize>),
    Done,
}

impl<'s, S> Walk<'s, S> {
    pub(super) fn new(sink: &'s mut S) -> Self {
        Self {
            sink,
            column: ColumnState::Outside,
        }
    }
}

/// `serialize_<integer>` of [`Walk`]: an exact `Leaf::Int` when the value fits in i64, else
/// the nearest f64 (`Leaf::BigInt`, as the module doc says).
macro_rules! integer_leaves {
    ($($method:ident: $ty:ty),* $(,)?) => {$(
        #[allow(clippy::cast_precision_loss)] // beyond i64: the nearest f64, as documented
        fn $method(self, v: $ty) -> Result<(), NpzError> {
            self.sink
                .leaf(i64::try_from(v).map_or_else(|_| Leaf::BigInt(v as f64), Leaf::Int));
            Ok(())
        }
    )*};
}

impl<'s, S: Sink> Walk<'s, S> {
    fn open_array(&mut self) -> Result<&mut Self, NpzError> {
        self.sink.begin_array();
        Ok(self)
    }

    fn open_object(&mut self) -> Result<&mut Self, NpzError> {
        self.sink.begin_object();
        Ok(self)
    }

    /// `{"variant": ` and the opening of its array or object (`open`).
    fn open_variant<'a>(
        &'a mut self,
        variant: &str,
        open: fn(&mut S),
    ) -> Result<Variant<'a, 's, S>, NpzError> {
        self.sink.begin_object();
        self.sink.key(variant, true)?;
        open(self.sink);
        Ok(Variant { walk: self })
    }
}

/// `serialize_tuple_variant` and `serialize_struct_variant` of [`Walk`]: `{"variant": ` and
/// an array or an object.
macro_rules! variant_openers {
    ($($method:ident -> $access:ident, $open:ident;)*) => {$(
        fn $method(
            self,
            _name: &'static str,
            _index: u32,
            variant: &'static str,
            _len: usize,
        ) -> Result<Self::$access, NpzError> {
            self.open_variant(variant, S::$open)
        }
    )*};
}

impl<'a, 's, S: Sink> ser::Serializer for &'a mut Walk<'s, S> {
    type Ok = ();
    type Error = NpzError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Variant<'a, 's, S>;
    type SerializeMap = Self;
    type SerializeStruct = Self;
    type SerializeStructVariant = Variant<'a, 's, S>;

    integer_leaves!(
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_i128: i128,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_u128: u128,
    );

    /// Not human-readable: a [`super::Column`] hands over its numbers at once.
    fn is_human_readable(&self) -> bool {
        false
    }

    fn serialize_bool(self, v: bool) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Bool(v));
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Result<(), NpzError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Float(v));
        Ok(())
    }
    fn serialize_char(self, v: char) -> Result<(), NpzError> {
        self.serialize_str(v.encode_utf8(&mut [0u8; 4]))
    }
    fn serialize_str(self, v: &str) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Str(v));
        Ok(())
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), NpzError> {
        match std::mem::replace(&mut self.column, ColumnState::Done) {
            ColumnState::Outside => self.column = ColumnState::Outside,
            ColumnState::Shape => {
                let shape = v
                    .chunks_exact(8)
                    .map(|d| {
                        let d: [u8; 8] = d.try_into().unwrap_or_default();
                        usize::try_from(u64::from_le_bytes(d)).unwrap_or(0)
                    })
                    .collect();
                self.column = ColumnState::Values(shape);
                return Ok(());
            }
            ColumnState::Values(shape) => {
                // The numbers come as the bytes of an `&[f64]`, so aligned; a copy otherwise.
                return match bytemuck::try_cast_slice::<u8, f64>(v) {
                    Ok(values) => self.sink.column(&shape, values),
                    Err(_) => {
                        let values: Vec<f64> = v
                            .chunks_exact(8)
                            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default()))
                            .collect();
                        self.sink.column(&shape, &values)
                    }
                };
            }
            ColumnState::Done => return Err(NpzError("a column has two fields".to_owned())),
        }
        self.sink.begin_array();
        for &b in v {
            self.sink.element()?;
            self.sink.leaf(Leaf::Int(i64::from(b)));
        }
        self.sink.end_array();
        Ok(())
    }
    fn serialize_none(self) -> Result<(), NpzError> {
        self.sink.leaf(Leaf::Null);
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), NpzError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), NpzError> {
        self.serialize_none()
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), NpzError> {
        self.serialize_none()
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<(), NpzError> {
        self.serialize_str(variant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        self.sink.begin_object();
        self.sink.key(variant, true)?;
        value.serialize(&mut *self)?;
        self.sink.end_object();
        Ok(())
    }
    fn serialize_seq(self, _len: Option<usize>) -> Result<Self, NpzError> {
        self.open_array()
    }
    fn serialize_tuple(self, _len: usize) -> Result<Self, NpzError> {
        self.open_array()
    }
    fn serialize_tuple_struct(self, name: &'static str, _len: usize) -> Result<Self, NpzError> {
        if name == super::COLUMN_TOKEN && self.column == ColumnState::Outside {
            self.column = ColumnState::Shape;
            return Ok(self);
        }
        self.open_array()
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self, NpzError> {
        self.open_object()
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self, NpzError> {
        self.open_object()
    }
    variant_openers!(
        serialize_tuple_variant -> SerializeTupleVariant, begin_array;
        serialize_struct_variant -> SerializeStructVariant, begin_object;
    );
}

/// The element-wise parts of an array (`SerializeSeq`, `SerializeTuple`, `SerializeTupleStruct`
/// differ only in the name of the element method).
macro_rules! array_elements {
    ($($access:ident::$method:ident),* $(,)?) => {$(
        impl<S: Sink> ser::$access for &mut Walk<'_, S> {
            type Ok = ();
            type Error = NpzError;
            #[inline]
            fn $method<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), NpzError> {
                self.sink.element()?;
                value.serialize(&mut **self)
            }
            fn end(self) -> Result<(), NpzError> {
                self.sink.end_array();
                Ok(())
            }
        }
    )*};
}

array_elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
);

impl<S: Sink> ser::SerializeTupleStruct for &mut Walk<'_, S> {
    type Ok = ();
    type Error = NpzError;
    #[inline]
    fn serialize_field<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), NpzError> {
        if self.column == ColumnState::Outside {
            self.sink.element()?;
        }
        value.serialize(&mut **self)
    }
    fn end(self) -> Result<(), NpzError> {
        if self.column == ColumnState::Outside {
            self.sink.end_array();
        } else {
            self.column = ColumnState::Outside;
        }
        Ok(())
    }
}

impl<S: Sink> ser::SerializeMap for &mut Walk<'_, S> {
    type Ok = ();
    type Error = NpzError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Result<(), NpzError> {
        let key = key.serialize(KeyString)?;
        self.sink.key(&key, false)
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), NpzError> {
        value.serialize(&mut **self)
    }
    fn end(self) -> Result<(), NpzError> {
        ser::SerializeStruct::end(self)
    }
}

impl<S: Sink> ser::SerializeStruct for &mut Walk<'_, S> {
    type Ok = ();
    type Error = NpzError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), NpzError> {
        self.sink.key(key, true)?;
        value.serialize(&mut **self)
    }
    fn end(self) -> Result<(), NpzError> {
        self.sink.end_object();
        Ok(())
    }
}

/// The inside of an externally tagged variant: `{"Variant": [...]}` or `{"Variant": {...}}`.
pub(super) struct Variant<'a, 's, S> {
    walk: &'a mut Walk<'s, S>,
}

/// The fields of a variant are those of the walk's own array or object, closed once more for
/// the `{"variant": …}` around it.
macro_rules! variant_fields {
    ($($access:ident via $inner:ident::$method:ident($($key:ident: $key_ty:ty)?), $close:ident;)*) => {$(
        impl<S: Sink> ser::$access for Variant<'_, '_, S> {
            type Ok = ();
            type Error = NpzError;
            fn $method<T: ?Sized + Serialize>(
                &mut self,
                $($key: $key_ty,)?
                value: &T,
            ) -> Result<(), NpzError> {
                ser::$inner::$method(&mut self.walk, $($key,)? value)
            }
            fn end(self) -> Result<(), NpzError> {
                self.walk.sink.$close();
                self.walk.sink.end_object();
                Ok(())
            }
        }
    )*};
}

variant_fields! {
    SerializeTupleVariant via SerializeTupleStruct::serialize_field(), end_array;
    SerializeStructVariant via SerializeStruct::serialize_field(key: &'static str), end_object;
}

/// Map keys as `serde_json` writes them: strings, and numbers, booleans and chars as text.
struct KeyString;

/// `serialize_<scalar>` of [`KeyString`] for scalars `serde_json` writes as their text.
macro_rules! key_as_text {
    ($($method:ident: $ty:ty),* $(,)?) => {$(
        fn $method(self, v: $ty) -> Result<String, NpzError> {
            Ok(v.to_string())
        }
    )*};
}

/// `serialize_<kind>` of [`KeyString`] for kinds `serde_json` refuses as a map key.
macro_rules! key_refused {
    ($($method:ident($($arg:ident: $ty:ty),*) -> $ok:ty, $what:literal;)*) => {$(
        fn $method(self, $($arg: $ty),*) -> Result<$ok, NpzError> {
            Err(NpzError(concat!("a map key is ", $what).to_owned()))
        }
    )*};
}

impl ser::Serializer for KeyString {
    type Ok = String;
    type Error = NpzError;
    type SerializeSeq = Impossible<String, NpzError>;
    type SerializeTuple = Impossible<String, NpzError>;
    type SerializeTupleStruct = Impossible<String, NpzError>;
    type SerializeTupleVariant = Impossible<String, NpzError>;
    type SerializeMap = Impossible<String, NpzError>;
    type SerializeStruct = Impossible<String, NpzError>;
    type SerializeStructVariant = Impossible<String, NpzError>;

    key_as_text!(
        serialize_bool: bool,
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_char: char,
        serialize_str: &str,
    );

    key_refused! {
        serialize_f32(_v: f32) -> String, "a float";
        serialize_f64(_v: f64) -> String, "a float";
        serialize_bytes(_v: &[u8]) -> String, "bytes";
        serialize_none() -> String, "null";
        serialize_unit() -> String, "null";
        serialize_unit_struct(_name: &'static str) -> String, "null";
        serialize_seq(_len: Option<usize>) -> Self::SerializeSeq, "a sequence";
        serialize_tuple(_len: usize) -> Self::SerializeTuple, "a sequence";
        serialize_tuple_struct(_name: &'static str, _len: usize)
            -> Self::SerializeTupleStruct, "a sequence";
        serialize_tuple_variant(
            _name: &'static str, _index: u32, _variant: &'static str, _len: usize
        ) -> Self::SerializeTupleVariant, "a sequence";
        serialize_map(_len: Option<usize>) -> Self::SerializeMap, "a map";
        serialize_struct(_name: &'static str, _len: usize) -> Self::SerializeStruct, "a map";
        serialize_struct_variant(
            _name: &'static str, _index: u32, _variant: &'static str, _len: usize
        ) -> Self::SerializeStructVariant, "a map";
    }

    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<String, NpzError> {
        value.serialize(self)
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<String, NpzError> {
        Ok(variant.to_owned())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<String, NpzError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _value: &T,
    ) -> Result<String, NpzError> {
        Err(NpzError("a map key is an enum".to_owned()))
    }
}
