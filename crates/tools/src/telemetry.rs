//! Telemetry channels for plots: a named struct of f64 scalars, fixed-length f64 arrays and
//! enumerations, declared once.
//!
//! [`telemetry_channel!`](crate::telemetry_channel) declares a channel as a struct: it
//! generates the struct (one field per channel field, filled by name), its [`TelemetrySpec`]
//! and the flattening of a sample into the declaration's order ([`Channel`]); log it with
//! [`Logger::register_channel`](crate::Logger::register_channel) and
//! [`Logger::log_sample`](crate::Logger::log_sample). Underneath, a sample is a flat `&[f64]` in
//! declaration order ([`Logger::log_telemetry`](crate::Logger::log_telemetry)).
//!
//! A sample on `/telemetry/joints` with fields `q` (array of 4) and `mode` (enumeration) is written
//! as `{"timestamp":{"sec":..,"nsec":..},"q":[..4 numbers..],"mode":2,"mode_name":"HOLD"}`; plot
//! it in Foxglove as `/telemetry/joints.q[0]` or `/telemetry/joints.mode`.

use std::fmt;

/// The shape of one telemetry field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldKind {
    /// One number.
    Scalar,
    /// A fixed number of numbers, e.g. one per joint.
    Array(usize),
    /// An index into `names` (given as an f64 holding a whole number); written as the index
    /// under the field's name and the name under `<field>_name`.
    Enumeration(Vec<String>),
}

/// One field of a telemetry channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TelemetryField {
    /// JSON key, e.g. `x_true`; letters, digits and `_` only.
    pub name: String,
    /// Unit of the value, e.g. `m`, `rad/s`, `N·m` (empty for a count or a code).
    pub unit: String,
    /// What the value is.
    pub description: String,
    pub kind: FieldKind,
}

impl TelemetryField {
    /// How many f64 values this field takes in a sample.
    pub fn width(&self) -> usize {
        match self.kind {
            FieldKind::Scalar | FieldKind::Enumeration(_) => 1,
            FieldKind::Array(n) => n,
        }
    }
}

/// The declaration of one telemetry channel: its topic, schema name and fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TelemetrySpec {
    /// MCAP topic, e.g. `/telemetry/base`.
    pub topic: String,
    /// Schema name, e.g. `freeflyer.BaseTelemetry`.
    pub schema_name: String,
    pub fields: Vec<TelemetryField>,
}

/// Why a telemetry spec cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SpecError {
    /// Field name empty, not `[A-Za-z0-9_]`, or `timestamp`.
    BadFieldName(String),
    /// Two fields, or a field and an enumeration's `<field>_name`, share a key.
    DuplicateField(String),
    /// An array of length zero or an enumeration without names.
    EmptyField(String),
    /// The topic does not start with `/`.
    BadTopic(String),
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadFieldName(n) => write!(
                f,
                "telemetry field name {n:?} must be non-empty [A-Za-z0-9_] and not \"timestamp\""
            ),
            Self::DuplicateField(n) => write!(f, "telemetry field {n:?} is declared twice"),
            Self::EmptyField(n) => write!(f, "telemetry field {n:?} has no elements"),
            Self::BadTopic(t) => write!(f, "telemetry topic {t:?} must start with '/'"),
        }
    }
}

impl TelemetrySpec {
    /// A channel on `topic` with schema `schema_name` and no fields yet.
    pub fn new(topic: impl Into<String>, schema_name: impl Into<String>) -> Self {
        Self {
            topic: topic.into(),
            schema_name: schema_name.into(),
            fields: Vec::new(),
        }
    }

    /// Adds a scalar field.
    #[must_use]
    pub fn scalar(self, name: &str, unit: &str, description: &str) -> Self {
        self.field(name, unit, description, FieldKind::Scalar)
    }

    /// Adds an array field of `len` numbers.
    #[must_use]
    pub fn array(self, name: &str, len: usize, unit: &str, description: &str) -> Self {
        self.field(name, unit, description, FieldKind::Array(len))
    }

    /// Adds an enumeration field whose value indexes `names`.
    #[must_use]
    pub fn enumeration(self, name: &str, names: &[&str], description: &str) -> Self {
        let names = names.iter().map(|s| (*s).to_owned()).collect();
        self.field(name, "", description, FieldKind::Enumeration(names))
    }

    fn field(mut self, name: &str, unit: &str, description: &str, kind: FieldKind) -> Self {
        self.fields.push(TelemetryField {
            name: name.to_owned(),
            unit: unit.to_owned(),
            description: description.to_owned(),
            kind,
        });
        self
    }

    /// Number of f64 values in one sample.
    pub fn sample_len(&self) -> usize {
        self.fields.iter().map(TelemetryField::width).sum()
    }

    /// Checks names and shapes so that every sample encodes to valid, unambiguous JSON.
    pub fn validate(&self) -> Result<(), SpecError> {
        if !self.topic.starts_with('/') {
            return Err(SpecError::BadTopic(self.topic.clone()));
        }
        let mut keys = std::collections::BTreeSet::new();
        for field in &self.fields {
            let ok = !field.name.is_empty()
                && field.name != "timestamp"
                && field
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ok {
                return Err(SpecError::BadFieldName(field.name.clone()));
            }
            match &field.kind {
                FieldKind::Array(0) => return Err(SpecError::EmptyField(field.name.clone())),
                FieldKind::Enumeration(names) if names.is_empty() => {
                    return Err(SpecError::EmptyField(field.name.clone()));
                }
                _ => {}
            }
            if !keys.insert(field.name.clone()) {
                return Err(SpecError::DuplicateField(field.name.clone()));
            }
            if matches!(field.kind, FieldKind::Enumeration(_))
                && !keys.insert(format!("{}_name", field.name))
            {
                return Err(SpecError::DuplicateField(format!("{}_name", field.name)));
            }
        }
        Ok(())
    }
}

/// Handle to a registered telemetry channel, returned by
/// [`Logger::register_telemetry`](crate::Logger::register_telemetry).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TelemetryChannel {
    pub(crate) index: usize,
    pub(crate) sample_len: usize,
    pub(crate) topic: String,
}

impl TelemetryChannel {
    /// The channel's topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
    /// Number of f64 values a sample must have.
    pub fn sample_len(&self) -> usize {
        self.sample_len
    }
}

/// A typed telemetry sample: its channel's declaration and its values in declaration order.
/// Implemented by [`telemetry_channel!`](crate::telemetry_channel).
pub trait Channel {
    /// The channel's declaration.
    fn spec() -> TelemetrySpec;
    /// Appends this sample's values in declaration order.
    fn values(&self, out: &mut Vec<f64>);
}

/// Handle to a registered typed channel `C`, returned by
/// [`Logger::register_channel`](crate::Logger::register_channel).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelOf<C> {
    channel: TelemetryChannel,
    sample: std::marker::PhantomData<fn(&C)>,
}

impl<C> ChannelOf<C> {
    pub(crate) fn new(channel: TelemetryChannel) -> Self {
        Self {
            channel,
            sample: std::marker::PhantomData,
        }
    }

    /// The channel underneath.
    pub fn untyped(&self) -> &TelemetryChannel {
        &self.channel
    }
}

/// Declares a telemetry channel as a struct whose fields are its fields:
///
/// ```
/// tools::telemetry_channel! {
///     /// `/telemetry/arm`: one arm.
///     pub struct Arm<const J: usize> = ("/telemetry/arm", "example.Arm") {
///         /// Joint angles.
///         q: array[J], "rad";
///         /// Tip speed.
///         speed: scalar, "m/s";
///         /// Controller state.
///         state: enumeration[&["OFF", "ON"]], "";
///     }
/// }
/// let sample = Arm::<2> { q: [0.1, 0.2], speed: 0.5, state: 1 };
/// # let _ = sample;
/// ```
///
/// A `scalar` field is an `f64`, an `array[N]` field `[f64; N]` (N a literal or one of the
/// struct's `const` parameters), an `enumeration[NAMES]` field a `usize` index into the
/// `&[&str]` expression `NAMES`. Each field's doc comment is its description in the schema. The
/// struct implements [`Channel`] and `Default` (zeros).
#[macro_export]
macro_rules! telemetry_channel {
    (
        $(#[doc = $doc:literal])*
        $vis:vis struct $name:ident $(<$(const $n:ident: usize),+>)? = ($topic:expr, $schema:expr) {
            $( $(#[doc = $fdoc:literal])* $field:ident: $kind:ident $([$arg:expr])?, $unit:literal; )*
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, PartialEq)]
        $vis struct $name $(<$(const $n: usize),+>)? {
            $( $(#[doc = $fdoc])* pub $field: $crate::telemetry_channel!(@type $kind $([$arg])?), )*
        }

        impl $(<$(const $n: usize),+>)? ::core::default::Default for $name $(<$($n),+>)? {
            fn default() -> Self {
                Self { $( $field: $crate::telemetry_channel!(@zero $kind $([$arg])?), )* }
            }
        }

        impl $(<$(const $n: usize),+>)? $crate::Channel for $name $(<$($n),+>)? {
            fn spec() -> $crate::TelemetrySpec {
                let spec = $crate::TelemetrySpec::new($topic, $schema);
                $( let spec = $crate::telemetry_channel!(
                    @spec spec, $field, $kind $([$arg])?, $unit, concat!($($fdoc),*).trim()
                ); )*
                spec
            }

            fn values(&self, out: &mut ::std::vec::Vec<f64>) {
                $( $crate::telemetry_channel!(@push out, self.$field, $kind); )*
            }
        }
    };
    (@type scalar) => { f64 };
    (@type array [$n:expr]) => { [f64; $n] };
    (@type enumeration [$names:expr]) => { usize };
    (@zero scalar) => { 0.0 };
    (@zero array [$n:expr]) => { [0.0; $n] };
    (@zero enumeration [$names:expr]) => { 0 };
    (@spec $s:ident, $f:ident, scalar, $unit:literal, $d:expr) => {
        $s.scalar(stringify!($f), $unit, $d)
    };
    (@spec $s:ident, $f:ident, array [$n:expr], $unit:literal, $d:expr) => {
        $s.array(stringify!($f), $n, $unit, $d)
    };
    (@spec $s:ident, $f:ident, enumeration [$names:expr], $unit:literal, $d:expr) => {
        $s.enumeration(stringify!($f), $names, $d)
    };
    (@push $out:ident, $v:expr, scalar) => { $out.push($v) };
    (@push $out:ident, $v:expr, array) => { $out.extend_from_slice(&$v) };
    (@push $out:ident, $v:expr, enumeration) => { $out.push($v as f64) };
}
