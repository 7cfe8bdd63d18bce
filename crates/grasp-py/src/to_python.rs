//! Reports and records of the core as Python objects: a serde serializer that builds them
//! directly (dicts, lists, floats, ints, strings, `None`), so Python never parses JSON that the
//! core wrote.
//!
//! It gives exactly the objects that `json.loads(serde_json::to_string(value))` gave, which the
//! Python side was written against, so its results stay bit for bit the same:
//!
//! - structs and maps become dicts in serialisation order (struct fields in declaration order);
//!   sequences, tuples and arrays become lists;
//! - an `f64` becomes the same Python float; a non-finite float becomes `None` (JSON has no
//!   NaN); an `f32` becomes the float of its shortest decimal form, as the JSON text did
//!   (`0.1f32` is `0.1`, not `0.10000000149011612`);
//! - enums are externally tagged (`"Variant"` or `{"Variant": ...}`); unit values and `None`
//!   are `None`; map keys are strings (integer keys written in decimal).
//!
//! pythonize (the serde bridge of PyO3) differs on exactly these points (tuples for arrays,
//! NaN for non-finite floats, `f32` widened), which is why the bindings carry their own.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use pyo3::IntoPyObjectExt;
use serde::ser::{self, Serialize};

use crate::errors::InternalError;

/// `value` as Python objects (see the module documentation for the mapping).
pub(crate) fn to_python<'py, T: Serialize + ?Sized>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    value.serialize(PySerializer { py }).map_err(|e| match e {
        ConvertError::Python(err) => err,
        ConvertError::Serde(message) => {
            InternalError::new_err(format!("report conversion: {message}"))
        }
    })
}

/// Why a value could not be converted.
#[derive(Debug)]
enum ConvertError {
    /// Building a Python object failed.
    Python(PyErr),
    /// The value's `Serialize` implementation (or a map key) refused.
    Serde(String),
}

impl std::fmt::Display for ConvertError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConvertError::Python(e) => write!(f, "{e}"),
            ConvertError::Serde(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for ConvertError {}

impl ser::Error for ConvertError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        ConvertError::Serde(msg.to_string())
    }
}

impl From<PyErr> for ConvertError {
    fn from(e: PyErr) -> Self {
        ConvertError::Python(e)
    }
}

type Result<T> = std::result::Result<T, ConvertError>;

#[derive(Clone, Copy)]
struct PySerializer<'py> {
    py: Python<'py>,
}

impl<'py> PySerializer<'py> {
    fn object<T: IntoPyObject<'py>>(self, value: T) -> Result<Bound<'py, PyAny>> {
        Ok(value.into_bound_py_any(self.py)?)
    }

    fn none(self) -> Result<Bound<'py, PyAny>> {
        Ok(self.py.None().into_bound(self.py))
    }

    fn float(self, value: f64) -> Result<Bound<'py, PyAny>> {
        if value.is_finite() {
            self.object(value)
        } else {
            self.none()
        }
    }

    /// `{variant: value}`, the externally tagged form of a non-unit enum variant.
    fn tagged(self, variant: &str, value: Bound<'py, PyAny>) -> Result<Bound<'py, PyAny>> {
        let dict = PyDict::new(self.py);
        dict.set_item(variant, value)?;
        Ok(dict.into_any())
    }
}

impl<'py> ser::Serializer for PySerializer<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;
    type SerializeSeq = ListBuilder<'py>;
    type SerializeTuple = ListBuilder<'py>;
    type SerializeTupleStruct = ListBuilder<'py>;
    type SerializeTupleVariant = ListBuilder<'py>;
    type SerializeMap = DictBuilder<'py>;
    type SerializeStruct = DictBuilder<'py>;
    type SerializeStructVariant = DictBuilder<'py>;

    fn serialize_bool(self, v: bool) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_i8(self, v: i8) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_i16(self, v: i16) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_i32(self, v: i32) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_i64(self, v: i64) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_i128(self, v: i128) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_u8(self, v: u8) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_u16(self, v: u16) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_u32(self, v: u32) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_u64(self, v: u64) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_u128(self, v: u128) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_f32(self, v: f32) -> Result<Self::Ok> {
        if !v.is_finite() {
            return self.none();
        }
        // The shortest decimal that reads back as `v`, read as an f64: what the JSON text
        // carried. `Display` prints that decimal and `parse` rounds it correctly.
        let decimal: f64 = v
            .to_string()
            .parse()
            .map_err(|e| ConvertError::Serde(format!("f32 {v}: {e}")))?;
        self.float(decimal)
    }

    fn serialize_f64(self, v: f64) -> Result<Self::Ok> {
        self.float(v)
    }

    fn serialize_char(self, v: char) -> Result<Self::Ok> {
        self.object(v.to_string())
    }

    fn serialize_str(self, v: &str) -> Result<Self::Ok> {
        self.object(v)
    }

    fn serialize_bytes(self, v: &[u8]) -> Result<Self::Ok> {
        // JSON writes bytes as a list of numbers.
        Ok(PyList::new(self.py, v)?.into_any())
    }

    fn serialize_none(self) -> Result<Self::Ok> {
        self.none()
    }

    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<Self::Ok> {
        value.serialize(self)
    }

    fn serialize_unit(self) -> Result<Self::Ok> {
        self.none()
    }

    fn serialize_unit_struct(self, _name: &'static str) -> Result<Self::Ok> {
        self.none()
    }

    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<Self::Ok> {
        self.object(variant)
    }

    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<Self::Ok> {
        value.serialize(self)
    }

    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<Self::Ok> {
        let inner = value.serialize(self)?;
        self.tagged(variant, inner)
    }

    fn serialize_seq(self, len: Option<usize>) -> Result<Self::SerializeSeq> {
        Ok(ListBuilder::new(self, len.unwrap_or(0), None))
    }

    fn serialize_tuple(self, len: usize) -> Result<Self::SerializeTuple> {
        Ok(ListBuilder::new(self, len, None))
    }

    fn serialize_tuple_struct(
        self,
        _name: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleStruct> {
        Ok(ListBuilder::new(self, len, None))
    }

    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleVariant> {
        Ok(ListBuilder::new(self, len, Some(variant)))
    }

    fn serialize_map(self, _len: Option<usize>) -> Result<Self::SerializeMap> {
        Ok(DictBuilder::new(self, None))
    }

    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self::SerializeStruct> {
        Ok(DictBuilder::new(self, None))
    }

    fn serialize_struct_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        _len: usize,
    ) -> Result<Self::SerializeStructVariant> {
        Ok(DictBuilder::new(self, Some(variant)))
    }
}

/// A list under construction; `variant` tags it when it holds a tuple variant's fields.
struct ListBuilder<'py> {
    serializer: PySerializer<'py>,
    items: Vec<Bound<'py, PyAny>>,
    variant: Option<&'static str>,
}

impl<'py> ListBuilder<'py> {
    fn new(serializer: PySerializer<'py>, len: usize, variant: Option<&'static str>) -> Self {
        ListBuilder {
            serializer,
            items: Vec::with_capacity(len),
            variant,
        }
    }

    fn push<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        self.items.push(value.serialize(self.serializer)?);
        Ok(())
    }

    fn finish(self) -> Result<Bound<'py, PyAny>> {
        let list = PyList::new(self.serializer.py, self.items)?.into_any();
        match self.variant {
            Some(variant) => self.serializer.tagged(variant, list),
            None => Ok(list),
        }
    }
}

impl<'py> ser::SerializeSeq for ListBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        self.push(value)
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

impl<'py> ser::SerializeTuple for ListBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        self.push(value)
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

impl<'py> ser::SerializeTupleStruct for ListBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_field<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        self.push(value)
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

impl<'py> ser::SerializeTupleVariant for ListBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_field<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        self.push(value)
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

/// A dict under construction; `variant` tags it when it holds a struct variant's fields.
struct DictBuilder<'py> {
    serializer: PySerializer<'py>,
    dict: Bound<'py, PyDict>,
    key: Option<Bound<'py, PyString>>,
    variant: Option<&'static str>,
}

impl<'py> DictBuilder<'py> {
    fn new(serializer: PySerializer<'py>, variant: Option<&'static str>) -> Self {
        DictBuilder {
            serializer,
            dict: PyDict::new(serializer.py),
            key: None,
            variant,
        }
    }

    fn finish(self) -> Result<Bound<'py, PyAny>> {
        let dict = self.dict.into_any();
        match self.variant {
            Some(variant) => self.serializer.tagged(variant, dict),
            None => Ok(dict),
        }
    }
}

/// A map key as the string JSON writes for it: strings as they are, integers in decimal.
fn key_text(key: Bound<'_, PyAny>) -> Result<Bound<'_, PyString>> {
    if let Ok(text) = key.cast::<PyString>() {
        return Ok(text.clone());
    }
    let is_integer =
        key.is_instance_of::<pyo3::types::PyInt>() && !key.is_instance_of::<pyo3::types::PyBool>();
    if is_integer {
        return Ok(key.str()?);
    }
    Err(ConvertError::Serde(format!(
        "map key must be a string or an integer, got {}",
        key.repr()?
    )))
}

impl<'py> ser::SerializeMap for DictBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Result<()> {
        let key = key.serialize(self.serializer)?;
        self.key = Some(key_text(key)?);
        Ok(())
    }

    fn serialize_value<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<()> {
        let key = self
            .key
            .take()
            .ok_or_else(|| ConvertError::Serde("map value without a key".into()))?;
        self.dict.set_item(key, value.serialize(self.serializer)?)?;
        Ok(())
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

impl<'py> ser::SerializeStruct for DictBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<()> {
        self.dict.set_item(key, value.serialize(self.serializer)?)?;
        Ok(())
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}

impl<'py> ser::SerializeStructVariant for DictBuilder<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = ConvertError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<()> {
        self.dict.set_item(key, value.serialize(self.serializer)?)?;
        Ok(())
    }

    fn end(self) -> Result<Self::Ok> {
        self.finish()
    }
}
