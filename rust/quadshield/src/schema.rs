//! Declared settings: every settings struct of the engine is declared once, with the
//! `settings!` macro, and everything else about it is derived from that declaration.
//!
//! A declaration gives, per field, the key users type, its Rust type, its default, its allowed
//! range and one line of documentation. From it come the struct itself and its `Default`, its
//! field-range checks ([`Settings::validate`]), the reading of a dynamic [`Value`] (a Python dict
//! in the bindings) into the struct, the struct as a [`Value`] (the defaults dicts), and the
//! [`FieldSpec`]s from which the project generates the documentation tables and the typed stubs.
//! Rules between fields (a ceiling above the ground, `count_min ≤ count_max`) are the one
//! hand-written part, [`SettingsCheck`].
//!
//! # The error rule
//!
//! The same for every settings dict, every nested dict and every sphere:
//!
//! - a key the settings do not have is [`Error::UnknownKey`];
//! - a value of the wrong type is [`Error::Type`];
//! - a value of the right type outside its range (or a dict missing a field it needs) is
//!   [`Error::InvalidArgument`].
//!
//! Each names the key as the user typed it, with the path of nested dicts and lists
//! (`reference.radius`, `obstacles[2].center`, `inertia[1]`) and the prefix the caller gives
//! (`shield.` for the shield's settings inside an environment's keywords).

use crate::error::{Error, Result};

/// A dynamic value: what a settings dict holds before it is read into a struct.
///
/// The bindings convert Python objects into values (a dict into [`Value::Map`], a list, tuple or
/// array into [`Value::List`], ...) without interpreting them; reading and checking are done here.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    Null,
    /// A bool.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A real number.
    Float(f64),
    /// A string.
    Str(String),
    /// A sequence.
    List(Vec<Value>),
    /// A dict with string keys, in the order given.
    Map(Vec<(String, Value)>),
    /// Any other object, by the name of its type (always refused).
    Other(String),
}

impl Value {
    /// The Python name of the value's type, for error messages.
    pub fn type_name(&self) -> &str {
        match self {
            Value::Null => "NoneType",
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::List(_) => "list",
            Value::Map(_) => "dict",
            Value::Other(name) => name,
        }
    }

    /// The value as a real number, if it is an int or a float (not a bool).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Int(i) => Some(i as f64),
            Value::Float(f) => Some(f),
            _ => None,
        }
    }

    /// The value of `key` in a map (`None` for other values or a missing key).
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Map(items) => items.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// A map from pairs (tests).
    #[cfg(test)]
    pub(crate) fn map(items: &[(&str, Value)]) -> Value {
        Value::Map(
            items
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect(),
        )
    }

    fn list_of_f64(values: &[f64]) -> Value {
        Value::List(values.iter().map(|&v| Value::Float(v)).collect())
    }
}

/// The allowed range of a field (per entry for arrays, on the value for optional fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// No constraint beyond the type.
    Any,
    /// A finite number.
    Finite,
    /// A finite number > 0.
    Positive,
    /// A finite number ≥ 0.
    NonNegative,
    /// A finite number in `[lo, hi]`, `[lo, hi)`, `(lo, hi]` or `(lo, hi)`.
    Interval {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
        /// Whether `lo` itself is allowed.
        lo_closed: bool,
        /// Whether `hi` itself is allowed.
        hi_closed: bool,
    },
    /// An integer in `lo..=hi`.
    Count {
        /// Smallest allowed.
        lo: usize,
        /// Largest allowed.
        hi: usize,
    },
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range::Interval {
            lo,
            hi,
            lo_closed: true,
            hi_closed: true,
        }
    }
    /// `[lo, hi)`.
    pub const fn closed_open(lo: f64, hi: f64) -> Range {
        Range::Interval {
            lo,
            hi,
            lo_closed: true,
            hi_closed: false,
        }
    }
    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Range {
        Range::Interval {
            lo,
            hi,
            lo_closed: false,
            hi_closed: false,
        }
    }
    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Range {
        Range::Interval {
            lo,
            hi,
            lo_closed: false,
            hi_closed: true,
        }
    }
    /// An integer ≥ `lo`.
    pub const fn at_least(lo: usize) -> Range {
        Range::Count { lo, hi: usize::MAX }
    }

    /// The range in words, for the documentation tables ("> 0", "[0, 1)", "1..=1000").
    pub fn describe(&self) -> String {
        match *self {
            Range::Any => "any".into(),
            Range::Finite => "finite".into(),
            Range::Positive => "> 0".into(),
            Range::NonNegative => "≥ 0".into(),
            Range::Interval {
                lo,
                hi,
                lo_closed,
                hi_closed,
            } => format!(
                "{}{}, {}{}",
                if lo_closed { "[" } else { "(" },
                short(lo),
                short(hi),
                if hi_closed { "]" } else { ")" }
            ),
            Range::Count { lo, hi } if hi == usize::MAX => format!("≥ {lo}"),
            Range::Count { lo, hi } => format!("{lo}..={hi}"),
        }
    }

    /// Checks a real number; the error names `key`.
    pub fn check_f64(&self, key: &str, v: f64) -> Result<()> {
        let ok = match *self {
            Range::Any => true,
            Range::Finite => v.is_finite(),
            Range::Positive => v.is_finite() && v > 0.0,
            Range::NonNegative => v.is_finite() && v >= 0.0,
            Range::Interval {
                lo,
                hi,
                lo_closed,
                hi_closed,
            } => {
                let above = if lo_closed { v >= lo } else { v > lo };
                let below = if hi_closed { v <= hi } else { v < hi };
                v.is_finite() && above && below
            }
            Range::Count { .. } => {
                debug_assert!(false, "`{key}`: an integer range on a real number");
                true
            }
        };
        if ok {
            return Ok(());
        }
        // The message only when it is needed (checks run on every call that takes settings).
        let expected = match *self {
            Range::Finite => "a finite number".to_string(),
            Range::Positive => "a finite number > 0".to_string(),
            Range::NonNegative => "a finite number >= 0".to_string(),
            _ => format!("a value in {}", self.describe()),
        };
        Err(Error::invalid(key, format!("expected {expected}, got {v}")))
    }

    /// Checks an integer; the error names `key`.
    pub fn check_count(&self, key: &str, v: usize) -> Result<()> {
        match *self {
            Range::Count { lo, hi } if v < lo || v > hi => {
                let expected = if hi == usize::MAX {
                    format!("an integer >= {lo}")
                } else {
                    format!("an integer in {lo}..={hi}")
                };
                Err(Error::invalid(key, format!("expected {expected}, got {v}")))
            }
            Range::Count { .. } | Range::Any => Ok(()),
            _ => {
                debug_assert!(false, "`{key}`: a real range on an integer");
                Ok(())
            }
        }
    }
}

/// A number as the documentation writes it (`0.05`, `1e-09`, `1e+06`).
fn short(v: f64) -> String {
    if v.is_infinite() {
        return if v > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// One field of a declared settings struct, as the documentation and the stubs show it.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSpec {
    /// The key users type.
    pub key: &'static str,
    /// The Python type a dict value may have (for the typed stubs), for example `float`,
    /// `Sequence[float]` or `float | None`.
    pub py_type: String,
    /// The default.
    pub default: Value,
    /// The allowed range in words ([`Range::describe`]).
    pub range: String,
    /// One line of documentation.
    pub doc: String,
    /// For nested settings (a dict of their own): their name and fields.
    pub nested: Option<(&'static str, Vec<FieldSpec>)>,
}

/// A type a settings field can have: read from a [`Value`], written back, checked against a
/// [`Range`].
pub trait Setting: Sized {
    /// The Python type a dict value may have (see [`FieldSpec::py_type`]).
    fn py_type() -> String;
    /// The value as a dynamic value.
    fn to_value(&self) -> Value;
    /// Reads `v` into `self`; errors name `key`. Nested settings apply their keys onto the
    /// current value, so absent keys keep it.
    fn read(&mut self, key: &str, v: &Value) -> Result<()>;
    /// Checks the value against `range`; errors name `key`.
    fn check(&self, key: &str, range: &Range) -> Result<()>;
    /// For nested settings: their name and fields, with this value's entries as defaults
    /// (documentation).
    fn nested(&self) -> Option<(&'static str, Vec<FieldSpec>)> {
        None
    }
}

/// The type error of `v` at `key`: "`key` must be `<expected>`, got `<type>`".
pub fn type_error(key: &str, expected: &str, v: &Value) -> Error {
    Error::Type {
        name: key.to_string(),
        expected: expected.to_string(),
        got: v.type_name().to_string(),
    }
}

impl Setting for f64 {
    fn py_type() -> String {
        "float".into()
    }
    fn to_value(&self) -> Value {
        Value::Float(*self)
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        *self = v
            .as_f64()
            .ok_or_else(|| type_error(key, "a real number", v))?;
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        range.check_f64(key, *self)
    }
}

/// A non-negative integer from a value: ints only; a negative one is out of range.
fn read_count(key: &str, v: &Value) -> Result<u64> {
    match *v {
        Value::Int(i) => u64::try_from(i)
            .map_err(|_| Error::invalid(key, format!("expected a non-negative integer, got {i}"))),
        _ => Err(type_error(key, "a non-negative integer", v)),
    }
}

impl Setting for usize {
    fn py_type() -> String {
        "int".into()
    }
    fn to_value(&self) -> Value {
        Value::Int(i64::try_from(*self).unwrap_or(i64::MAX))
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        let n = read_count(key, v)?;
        *self = usize::try_from(n)
            .map_err(|_| Error::invalid(key, format!("expected a smaller integer, got {n}")))?;
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        range.check_count(key, *self)
    }
}

impl Setting for u32 {
    fn py_type() -> String {
        "int".into()
    }
    fn to_value(&self) -> Value {
        Value::Int(i64::from(*self))
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        let n = read_count(key, v)?;
        *self = u32::try_from(n)
            .map_err(|_| Error::invalid(key, format!("expected a smaller integer, got {n}")))?;
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        range.check_count(key, *self as usize)
    }
}

impl Setting for bool {
    fn py_type() -> String {
        "bool".into()
    }
    fn to_value(&self) -> Value {
        Value::Bool(*self)
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        match *v {
            Value::Bool(b) => {
                *self = b;
                Ok(())
            }
            _ => Err(type_error(key, "a bool", v)),
        }
    }
    fn check(&self, _key: &str, _range: &Range) -> Result<()> {
        Ok(())
    }
}

impl<const N: usize> Setting for [f64; N] {
    fn py_type() -> String {
        "Sequence[float]".into()
    }
    fn to_value(&self) -> Value {
        Value::list_of_f64(self)
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        let expected = format!("a sequence of {N} numbers");
        let Value::List(items) = v else {
            return Err(type_error(key, &expected, v));
        };
        let values = items
            .iter()
            .map(Value::as_f64)
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| type_error(key, &expected, v))?;
        *self = values.try_into().map_err(|values: Vec<f64>| {
            Error::invalid(key, format!("must have {N} entries, got {}", values.len()))
        })?;
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        for (i, v) in self.iter().enumerate() {
            range.check_f64(&format!("{key}[{i}]"), *v)?;
        }
        Ok(())
    }
}

/// Reads a fixed-length array that also takes one number for every entry (the fields that
/// `settings!` declares with `broadcast = true`).
pub fn read_broadcast<const N: usize>(out: &mut [f64; N], key: &str, v: &Value) -> Result<()> {
    match v.as_f64() {
        Some(x) => {
            *out = [x; N];
            Ok(())
        }
        None => out.read(key, v).map_err(|e| match e {
            Error::Type { .. } => {
                type_error(key, &format!("a number or a sequence of {N} numbers"), v)
            }
            e => e,
        }),
    }
}

impl Setting for Option<f64> {
    fn py_type() -> String {
        "float | None".into()
    }
    fn to_value(&self) -> Value {
        match self {
            Some(v) => Value::Float(*v),
            None => Value::Null,
        }
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        *self = match v {
            Value::Null => None,
            _ => Some(
                v.as_f64()
                    .ok_or_else(|| type_error(key, "a real number or None", v))?,
            ),
        };
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        match self {
            Some(v) => range.check_f64(key, *v),
            None => Ok(()),
        }
    }
}

impl Setting for Option<usize> {
    fn py_type() -> String {
        "int | None".into()
    }
    fn to_value(&self) -> Value {
        match self {
            Some(v) => v.to_value(),
            None => Value::Null,
        }
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        *self = match v {
            Value::Null => None,
            Value::Int(_) => {
                let mut n = 0usize;
                n.read(key, v)?;
                Some(n)
            }
            _ => return Err(type_error(key, "a non-negative integer or None", v)),
        };
        Ok(())
    }
    fn check(&self, key: &str, range: &Range) -> Result<()> {
        match self {
            Some(v) => range.check_count(key, *v),
            None => Ok(()),
        }
    }
}

/// The declared settings structs: what `settings!` implements.
pub trait Settings: SettingsCheck + Sized + Clone + Default {
    /// The name of the struct's dict in the documentation and the stubs (`"shield"`).
    const NAME: &'static str;
    /// What an error calls one of its keys ("setting", "MPC setting", "field").
    const NOUN: &'static str;
    /// Every field, flattened members included, in declaration order, with this value's
    /// entries as the defaults shown (a preset's specs show the preset).
    fn specs(&self) -> Vec<FieldSpec>;
    /// The fields with the struct's `Default` as defaults.
    fn fields() -> Vec<FieldSpec> {
        Self::default().specs()
    }
    /// Every key, flattened members included.
    fn keys() -> Vec<&'static str> {
        Self::fields().into_iter().map(|f| f.key).collect()
    }
    /// Sets one key (flattened members included); `Ok(false)` when there is no such key.
    fn set(&mut self, prefix: &str, key: &str, v: &Value) -> Result<bool>;
    /// Appends every key and its value (flattened members included).
    fn write(&self, out: &mut Vec<(String, Value)>);
    /// Checks every field against its declared range (nested settings included), then the
    /// rules between fields ([`SettingsCheck::check_fields`]); errors name the key with `prefix`.
    fn validate_in(&self, prefix: &str) -> Result<()>;
    /// Derives what follows from the keys given: the flattened members'
    /// [`SettingsCheck::finish_fields`], then this struct's.
    fn finish(&mut self, prefix: &str, given: &[&str]) -> Result<()>;

    /// Checks every field; errors name the key as typed.
    fn validate(&self) -> Result<()> {
        self.validate_in("")
    }

    /// Applies the keys of the map `v` onto `self` (absent keys keep their value), then
    /// [`Settings::finish`]. Does not validate: the caller validates the whole once.
    fn apply(&mut self, prefix: &str, v: &Value) -> Result<()> {
        let Value::Map(items) = v else {
            let name = prefix.trim_end_matches('.');
            let name = if name.is_empty() { Self::NAME } else { name };
            return Err(type_error(name, "a dict", v));
        };
        let mut given = Vec::with_capacity(items.len());
        for (key, value) in items {
            if !self.set(prefix, key, value)? {
                if let Some((_, by)) = Self::renamed().iter().find(|(old, _)| old == key) {
                    return Err(Error::invalid(
                        format!("{prefix}{key}"),
                        format!("was replaced by {by}"),
                    ));
                }
                return Err(Error::UnknownKey {
                    noun: Self::NOUN.to_string(),
                    name: format!("{prefix}{key}"),
                    expected: Self::keys().join(", "),
                });
            }
            given.push(key.as_str());
        }
        self.finish(prefix, &given)
    }

    /// `base` with the keys of `v` applied, validated (errors prefixed with `prefix`).
    fn from_value_on(base: Self, prefix: &str, v: &Value) -> Result<Self> {
        let mut s = base;
        s.apply(prefix, v)?;
        s.validate_in(prefix)?;
        Ok(s)
    }

    /// Every key and its value as a [`Value::Map`].
    fn to_map(&self) -> Value {
        let mut out = Vec::new();
        self.write(&mut out);
        Value::Map(out)
    }
}

/// The one line of documentation of a field from its doc comment lines.
#[doc(hidden)]
pub fn doc_line(lines: &[&str]) -> String {
    lines
        .iter()
        .map(|l| l.trim())
        .collect::<Vec<_>>()
        .join(" ")
        .trim()
        .to_string()
}

/// Declares a settings struct (see the [module documentation](self)):
///
/// ```text
/// settings! {
///     /// Doc of the struct.
///     #[derive(Debug, Clone, PartialEq)]
///     pub struct Name: "dict name", "noun" {
///         /// One line of doc.
///         key: Type = default, range = Range::Positive;
///         key: Type = default;                            // Range::Any
///         key: [f64; N] = d, range = r, broadcast = true;  // also takes one number for all
///     }
///     flatten {
///         /// Doc.
///         member: Other = default;                        // Other's keys at this level
///     }
/// }
/// ```
macro_rules! settings {
    (@range) => { $crate::schema::Range::Any };
    (@range $r:expr) => { $r };
    (@read $self:ident $field:ident $key:ident $v:ident) => {
        $crate::schema::Setting::read(&mut $self.$field, &$key, $v)
    };
    (@read $self:ident $field:ident $key:ident $v:ident true) => {
        $crate::schema::read_broadcast(&mut $self.$field, &$key, $v)
    };
    (@py $ty:ty) => { <$ty as $crate::schema::Setting>::py_type() };
    (@py $ty:ty, true) => {
        format!("float | {}", <$ty as $crate::schema::Setting>::py_type())
    };
    (
        $(#[$meta:meta])*
        pub struct $name:ident : $dict:literal, $noun:literal {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr
                    $(, range = $range:expr)? $(, broadcast = $broadcast:tt)? ;
            )*
        }
        $(flatten {
            $(
                $(#[doc = $fdoc:literal])*
                $ffield:ident : $fty:ty = $fdefault:expr ;
            )*
        })?
    ) => {
        $(#[$meta])*
        pub struct $name {
            $( $(#[doc = $doc])* pub $field: $ty, )*
            $($( $(#[doc = $fdoc])* pub $ffield: $fty, )*)?
        }

        impl Default for $name {
            fn default() -> Self {
                $name {
                    $( $field: $default, )*
                    $($( $ffield: $fdefault, )*)?
                }
            }
        }

        impl $crate::schema::Settings for $name {
            const NAME: &'static str = $dict;
            const NOUN: &'static str = $noun;

            fn specs(&self) -> Vec<$crate::schema::FieldSpec> {
                let d = self;
                #[allow(unused_mut)]
                let mut out = vec![
                    $(
                        $crate::schema::FieldSpec {
                            key: stringify!($field),
                            py_type: settings!(@py $ty $(, $broadcast)?),
                            default: $crate::schema::Setting::to_value(&d.$field),
                            range: settings!(@range $($range)?).describe(),
                            doc: $crate::schema::doc_line(&[$($doc),*]),
                            nested: $crate::schema::Setting::nested(&d.$field),
                        },
                    )*
                ];
                $($( out.extend($crate::schema::Settings::specs(&d.$ffield)); )*)?
                out
            }

            fn set(
                &mut self,
                prefix: &str,
                key: &str,
                v: &$crate::schema::Value,
            ) -> $crate::error::Result<bool> {
                match key {
                    $(
                        stringify!($field) => {
                            let name = format!("{prefix}{key}");
                            settings!(@read self $field name v $($broadcast)?)?;
                            Ok(true)
                        }
                    )*
                    _ => {
                        $($(
                            if $crate::schema::Settings::set(&mut self.$ffield, prefix, key, v)? {
                                return Ok(true);
                            }
                        )*)?
                        Ok(false)
                    }
                }
            }

            fn write(&self, out: &mut Vec<(String, $crate::schema::Value)>) {
                $( out.push((
                    stringify!($field).to_string(),
                    $crate::schema::Setting::to_value(&self.$field),
                )); )*
                $($( $crate::schema::Settings::write(&self.$ffield, out); )*)?
            }

            fn validate_in(&self, prefix: &str) -> $crate::error::Result<()> {
                $(
                    $crate::schema::Setting::check(
                        &self.$field,
                        &format!("{prefix}{}", stringify!($field)),
                        &settings!(@range $($range)?),
                    )?;
                )*
                $($( $crate::schema::Settings::validate_in(&self.$ffield, prefix)?; )*)?
                <$name as $crate::schema::SettingsCheck>::check_fields(self, prefix)
            }

            fn finish(&mut self, prefix: &str, given: &[&str]) -> $crate::error::Result<()> {
                $($( $crate::schema::Settings::finish(&mut self.$ffield, prefix, given)?; )*)?
                <$name as $crate::schema::SettingsCheck>::finish_fields(self, prefix, given)
            }
        }

        impl $crate::schema::Setting for $name {
            fn py_type() -> String {
                let dict = $crate::schema::dict_type_name($dict);
                let presets = <$name as $crate::schema::SettingsCheck>::preset_names();
                if presets.is_empty() {
                    dict
                } else {
                    let names: Vec<String> = presets.iter().map(|p| format!("\"{p}\"")).collect();
                    format!("Literal[{}] | {dict}", names.join(", "))
                }
            }
            fn to_value(&self) -> $crate::schema::Value {
                $crate::schema::Settings::to_map(self)
            }
            fn read(&mut self, key: &str, v: &$crate::schema::Value) -> $crate::error::Result<()> {
                if let $crate::schema::Value::Str(name) = v {
                    if !<$name as $crate::schema::SettingsCheck>::preset_names().is_empty() {
                        *self = <$name as $crate::schema::SettingsCheck>::preset_named(key, name)?;
                        return Ok(());
                    }
                }
                $crate::schema::Settings::apply(self, &format!("{key}."), v)
            }
            fn check(&self, key: &str, _range: &$crate::schema::Range) -> $crate::error::Result<()> {
                $crate::schema::Settings::validate_in(self, &format!("{key}."))
            }
            fn nested(&self) -> Option<(&'static str, Vec<$crate::schema::FieldSpec>)> {
                Some(($dict, $crate::schema::Settings::specs(self)))
            }
        }
    };
}
pub(crate) use settings;

/// The hand-written part of a declared settings struct: rules between fields and derived values.
/// Every struct declared with `settings!` implements it (most with the empty defaults).
pub trait SettingsCheck {
    /// The rules between fields, with `prefix` for error names.
    fn check_fields(&self, _prefix: &str) -> Result<()> {
        Ok(())
    }
    /// Called once the keys of a dict are applied, with the keys given: derives what follows
    /// from them (the motor limits from the mass, say).
    fn finish_fields(&mut self, _prefix: &str, _given: &[&str]) -> Result<()> {
        Ok(())
    }
    /// Keys that are no longer there, each with what replaced them (an error says so).
    fn renamed() -> &'static [(&'static str, &'static str)]
    where
        Self: Sized,
    {
        &[]
    }
    /// The names a nested struct also takes instead of a dict (its presets); none by default.
    fn preset_names() -> &'static [&'static str]
    where
        Self: Sized,
    {
        &[]
    }
    /// The preset `name` (one of [`SettingsCheck::preset_names`]), or the error naming `key`.
    fn preset_named(key: &str, name: &str) -> Result<Self>
    where
        Self: Sized,
    {
        Err(Error::invalid(key, format!("must be a dict, got '{name}'")))
    }
}

/// The stub type of a settings dict named `dict` (`reference` → `_ReferenceDict`).
pub fn dict_type_name(dict: &str) -> String {
    let camel: String = dict
        .split('_')
        .map(|w| {
            let mut c = w.chars();
            match c.next() {
                Some(f) => f.to_uppercase().chain(c).collect::<String>(),
                None => String::new(),
            }
        })
        .collect();
    format!("_{camel}Dict")
}

/// Declares a string choice: an enum whose values users write as strings.
///
/// ```text
/// choice! {
///     /// Doc.
///     pub enum Name { /// Doc. A = "a", /// Doc. B = "b" }
/// }
/// ```
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[doc = $doc:literal])* $variant:ident = $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        pub enum $name {
            $( $(#[doc = $doc])* $variant, )+
        }

        impl $name {
            /// Every value and its name, in declaration order.
            pub const ALL: &'static [($name, &'static str)] = &[$(($name::$variant, $text)),+];

            /// The name users write.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }
        }

        impl $crate::schema::Setting for $name {
            fn py_type() -> String {
                let names: Vec<String> = Self::ALL.iter().map(|(_, n)| format!("\"{n}\"")).collect();
                format!("Literal[{}]", names.join(", "))
            }
            fn to_value(&self) -> $crate::schema::Value {
                $crate::schema::Value::Str(self.name().to_string())
            }
            fn read(&mut self, key: &str, v: &$crate::schema::Value) -> $crate::error::Result<()> {
                *self = $crate::schema::read_choice(key, v, Self::ALL)?;
                Ok(())
            }
            fn check(&self, _key: &str, _range: &$crate::schema::Range) -> $crate::error::Result<()> {
                Ok(())
            }
        }
    };
}
pub(crate) use choice;

/// Reads one of the names of `options`: a string that is not one of them is out of range, any
/// other value the wrong type.
pub fn read_choice<T: Copy>(key: &str, v: &Value, options: &[(T, &str)]) -> Result<T> {
    let listed = options
        .iter()
        .map(|(_, o)| format!("'{o}'"))
        .collect::<Vec<_>>()
        .join(", ");
    let Value::Str(s) = v else {
        return Err(type_error(key, &format!("one of {listed}"), v));
    };
    options
        .iter()
        .find(|(_, o)| o == s)
        .map(|(t, _)| *t)
        .ok_or_else(|| Error::invalid(key, format!("must be one of {listed}, got '{s}'")))
}

#[cfg(test)]
mod tests {
    use super::*;

    settings! {
        /// A struct for the tests.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Inner: "inner", "field" {
            /// A positive number.
            x: f64 = 1.0, range = Range::Positive;
        }
    }
    impl SettingsCheck for Inner {}

    choice! {
        /// A choice.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Pick {
            /// One.
            One = "one",
            /// Two.
            Two = "two",
        }
    }

    settings! {
        /// The outer struct.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Outer: "outer", "setting" {
            /// A count.
            n: usize = 3, range = Range::Count { lo: 1, hi: 10 };
            /// Two numbers.
            pair: [f64; 2] = [0.5, 0.25], range = Range::NonNegative, broadcast = true;
            /// Nested.
            inner: Inner = Inner::default();
            /// A choice.
            pick: Pick = Pick::One;
            /// Optional.
            limit: Option<f64> = None, range = Range::open(0.0, 2.0);
        }
        flatten {
            /// Flattened.
            flat: Inner = Inner { x: 2.0 };
        }
    }
    impl SettingsCheck for Outer {
        fn check_fields(&self, prefix: &str) -> Result<()> {
            if self.pair[0] < self.pair[1] {
                return Err(Error::invalid(
                    format!("{prefix}pair"),
                    "must be decreasing",
                ));
            }
            Ok(())
        }
    }

    fn err(v: Value) -> Error {
        Outer::from_value_on(Outer::default(), "p.", &v).unwrap_err()
    }

    #[test]
    fn reads_writes_and_documents_every_field() {
        let keys = Outer::keys();
        assert_eq!(keys, ["n", "pair", "inner", "pick", "limit", "x"]);
        let v = Value::map(&[
            ("n", Value::Int(7)),
            ("pair", Value::Float(0.75)),
            ("inner", Value::map(&[("x", Value::Int(4))])),
            ("pick", Value::Str("two".into())),
            ("limit", Value::Float(1.5)),
            ("x", Value::Float(9.0)),
        ]);
        let o = Outer::from_value_on(Outer::default(), "", &v).unwrap();
        assert_eq!(o.n, 7);
        assert_eq!(o.pair, [0.75, 0.75]);
        assert_eq!(o.inner.x, 4.0);
        assert_eq!(o.pick, Pick::Two);
        assert_eq!(o.limit, Some(1.5));
        assert_eq!(o.flat.x, 9.0);
        // Round trip through the map.
        assert_eq!(
            Outer::from_value_on(Outer::default(), "", &o.to_map()).unwrap(),
            o
        );
        let f = Outer::fields();
        assert_eq!(f[0].range, "1..=10");
        assert_eq!(f[1].py_type, "float | Sequence[float]");
        assert_eq!(f[2].nested.as_ref().unwrap().0, "inner");
        assert_eq!(f[3].py_type, "Literal[\"one\", \"two\"]");
        assert_eq!(f[4].default, Value::Null);
        assert_eq!(f[4].doc, "Optional.");
        assert_eq!(f[5].default, Value::Float(2.0));
    }

    #[test]
    fn one_error_rule_naming_the_key_as_typed() {
        let unknown = err(Value::map(&[("nope", Value::Int(1))]));
        assert!(matches!(unknown, Error::UnknownKey { ref name, .. } if name == "p.nope"));
        let nested = err(Value::map(&[(
            "inner",
            Value::map(&[("y", Value::Int(1))]),
        )]));
        assert!(matches!(nested, Error::UnknownKey { ref name, .. } if name == "p.inner.y"));
        for (bad, key) in [
            (("n", Value::Float(2.0)), "p.n"),
            (("n", Value::Bool(true)), "p.n"),
            (("pair", Value::Str("ab".into())), "p.pair"),
            (("pick", Value::Int(1)), "p.pick"),
            (("limit", Value::Str("x".into())), "p.limit"),
            (("inner", Value::Int(1)), "p.inner"),
        ] {
            match err(Value::map(&[bad])) {
                Error::Type { name, .. } => assert_eq!(name, key),
                e => panic!("{e:?}"),
            }
        }
        for (bad, key) in [
            (("n", Value::Int(0)), "p.n"),
            (("n", Value::Int(-1)), "p.n"),
            (("pair", Value::List(vec![Value::Int(1)])), "p.pair"),
            (("pair", Value::Float(-1.0)), "p.pair[0]"),
            (("pick", Value::Str("three".into())), "p.pick"),
            (("limit", Value::Float(2.0)), "p.limit"),
            (
                ("inner", Value::map(&[("x", Value::Float(0.0))])),
                "p.inner.x",
            ),
            (("x", Value::Float(f64::NAN)), "p.x"),
            (
                ("pair", Value::List(vec![Value::Int(0), Value::Int(1)])),
                "p.pair",
            ),
        ] {
            match err(Value::map(&[bad])) {
                Error::InvalidArgument { name, .. } => assert_eq!(name, key),
                e => panic!("{e:?}"),
            }
        }
        assert!(matches!(err(Value::Int(3)), Error::Type { ref name, .. } if name == "p"));
    }
}
