//! JSON conversion of LCM values (feature `json`), for tools that print or compare messages.
//!
//! Structs become objects with their members in declaration order, arrays become arrays,
//! `byte` and integers become numbers, NaN and infinities become `null` (JSON has none; `null`
//! reads back as NaN). Generated types implement [`ToJson`] when the generator's `json` option
//! is on.

pub use serde_json;
use serde_json::Value;

/// Why a JSON value does not fit an LCM type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct JsonError {
    /// Where in the value, e.g. `.q[3]`.
    pub path: String,
    pub message: String,
}

impl JsonError {
    /// An error at the top of a value.
    pub fn new(message: impl Into<String>) -> JsonError {
        JsonError {
            path: String::new(),
            message: message.into(),
        }
    }

    /// The same error one level further down.
    pub fn within(mut self, segment: &str) -> JsonError {
        self.path.insert_str(0, segment);
        self
    }
}

/// Conversion between an LCM value and JSON.
pub trait ToJson: Sized {
    fn to_json(&self) -> Value;
    fn from_json(v: &Value) -> Result<Self, JsonError>;
}

macro_rules! json_int {
    ($($t:ty),*) => {$(
        impl ToJson for $t {
            fn to_json(&self) -> Value {
                Value::from(*self)
            }
            fn from_json(v: &Value) -> Result<Self, JsonError> {
                v.as_i64()
                    .and_then(|x| <$t>::try_from(x).ok())
                    .ok_or_else(|| JsonError::new(format!("expected {}, found {v}", stringify!($t))))
            }
        }
    )*};
}
json_int!(i8, i16, i32, i64, u8);

macro_rules! json_float {
    ($($t:ty),*) => {$(
        impl ToJson for $t {
            fn to_json(&self) -> Value {
                serde_json::Number::from_f64(f64::from(*self)).map_or(Value::Null, Value::Number)
            }
            fn from_json(v: &Value) -> Result<Self, JsonError> {
                match v {
                    Value::Null => Ok(<$t>::NAN),
                    // Narrowing to f32 is the point: the value was an f32 to begin with.
                    _ => v.as_f64().map(|x| x as $t).ok_or_else(|| {
                        JsonError::new(format!("expected a number, found {v}"))
                    }),
                }
            }
        }
    )*};
}
json_float!(f32, f64);

impl ToJson for bool {
    fn to_json(&self) -> Value {
        Value::Bool(*self)
    }
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        v.as_bool()
            .ok_or_else(|| JsonError::new(format!("expected a boolean, found {v}")))
    }
}

impl ToJson for String {
    fn to_json(&self) -> Value {
        Value::String(self.clone())
    }
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| JsonError::new(format!("expected a string, found {v}")))
    }
}

fn elements(v: &Value) -> Result<&Vec<Value>, JsonError> {
    v.as_array()
        .ok_or_else(|| JsonError::new(format!("expected an array, found {v}")))
}

impl<T: ToJson> ToJson for Vec<T> {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(ToJson::to_json).collect())
    }
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        elements(v)?
            .iter()
            .enumerate()
            .map(|(i, e)| T::from_json(e).map_err(|err| err.within(&format!("[{i}]"))))
            .collect()
    }
}

impl<T: ToJson + Default, const N: usize> ToJson for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(ToJson::to_json).collect())
    }
    fn from_json(v: &Value) -> Result<Self, JsonError> {
        let items = elements(v)?;
        if items.len() != N {
            return Err(JsonError::new(format!(
                "expected {N} elements, found {}",
                items.len()
            )));
        }
        let mut out: [T; N] = std::array::from_fn(|_| T::default());
        for (i, (o, e)) in out.iter_mut().zip(items).enumerate() {
            *o = T::from_json(e).map_err(|err| err.within(&format!("[{i}]")))?;
        }
        Ok(out)
    }
}

/// Reads member `name` of a JSON object (used by generated code).
pub fn member<T: ToJson>(obj: &serde_json::Map<String, Value>, name: &str) -> Result<T, JsonError> {
    let v = obj
        .get(name)
        .ok_or_else(|| JsonError::new(format!("missing member `{name}`")))?;
    T::from_json(v).map_err(|e| e.within(&format!(".{name}")))
}

/// The object behind a JSON value (used by generated code).
pub fn object(v: &Value) -> Result<&serde_json::Map<String, Value>, JsonError> {
    v.as_object()
        .ok_or_else(|| JsonError::new(format!("expected an object, found {v}")))
}
