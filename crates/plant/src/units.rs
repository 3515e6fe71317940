//! Physical quantities in spec files: a bare number is in SI units; a string `"<number> <unit>"`
//! may name a unit of the field's dimension, which is converted to SI. A unit of the wrong
//! dimension (`mass = "3 m"`) is an error, so a slip of units is caught at load time.

use core::fmt;

use serde::Deserializer;
use serde::de::{self, SeqAccess, Visitor};

/// The physical dimension a field expects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// kg.
    Mass,
    /// m.
    Length,
    /// s.
    Time,
    /// kg·m².
    Inertia,
    /// N.
    Force,
    /// N·m.
    Torque,
    /// rad.
    Angle,
    /// rad/s.
    AngularRate,
    /// m/s.
    Speed,
    /// m/s².
    Acceleration,
    /// kg/s.
    MassFlow,
    /// Pa.
    Pressure,
    /// J.
    Energy,
    /// W.
    Power,
    /// V.
    Voltage,
    /// Hz.
    Frequency,
    /// A pure number.
    Ratio,
}

impl Dim {
    /// The SI unit's symbol.
    pub fn si(self) -> &'static str {
        match self {
            Dim::Mass => "kg",
            Dim::Length => "m",
            Dim::Time => "s",
            Dim::Inertia => "kg·m²",
            Dim::Force => "N",
            Dim::Torque => "N·m",
            Dim::Angle => "rad",
            Dim::AngularRate => "rad/s",
            Dim::Speed => "m/s",
            Dim::Acceleration => "m/s²",
            Dim::MassFlow => "kg/s",
            Dim::Pressure => "Pa",
            Dim::Energy => "J",
            Dim::Power => "W",
            Dim::Voltage => "V",
            Dim::Frequency => "Hz",
            Dim::Ratio => "1",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Dim::Mass => "a mass",
            Dim::Length => "a length",
            Dim::Time => "a time",
            Dim::Inertia => "a moment of inertia",
            Dim::Force => "a force",
            Dim::Torque => "a torque",
            Dim::Angle => "an angle",
            Dim::AngularRate => "an angular rate",
            Dim::Speed => "a speed",
            Dim::Acceleration => "an acceleration",
            Dim::MassFlow => "a mass flow",
            Dim::Pressure => "a pressure",
            Dim::Energy => "an energy",
            Dim::Power => "a power",
            Dim::Voltage => "a voltage",
            Dim::Frequency => "a frequency",
            Dim::Ratio => "a pure number",
        }
    }

    /// Units accepted for this dimension and their factor to SI.
    fn units(self) -> &'static [(&'static str, f64)] {
        const DEG: f64 = core::f64::consts::PI / 180.0;
        match self {
            Dim::Mass => &[("kg", 1.0), ("g", 1e-3)],
            Dim::Length => &[
                ("m", 1.0),
                ("cm", 1e-2),
                ("mm", 1e-3),
                ("ft", 0.3048),
                ("in", 0.0254),
            ],
            Dim::Time => &[("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("min", 60.0)],
            Dim::Inertia => &[
                ("kg·m²", 1.0),
                ("kg*m^2", 1.0),
                ("kg m^2", 1.0),
                ("kg m2", 1.0),
            ],
            Dim::Force => &[("N", 1.0), ("mN", 1e-3)],
            Dim::Torque => &[
                ("N·m", 1.0),
                ("N*m", 1.0),
                ("N m", 1.0),
                ("Nm", 1.0),
                ("mN·m", 1e-3),
            ],
            Dim::Angle => &[("rad", 1.0), ("mrad", 1e-3), ("urad", 1e-6), ("deg", DEG)],
            Dim::AngularRate => &[("rad/s", 1.0), ("mrad/s", 1e-3), ("deg/s", DEG)],
            Dim::Speed => &[("m/s", 1.0), ("mm/s", 1e-3)],
            Dim::Acceleration => &[("m/s²", 1.0), ("m/s^2", 1.0), ("g", 9.80665)],
            Dim::MassFlow => &[("kg/s", 1.0), ("g/s", 1e-3)],
            Dim::Pressure => &[
                ("Pa", 1.0),
                ("kPa", 1e3),
                ("MPa", 1e6),
                ("bar", 1e5),
                ("psi", 6_894.757_293_168),
            ],
            Dim::Energy => &[("J", 1.0), ("kJ", 1e3), ("Wh", 3_600.0)],
            Dim::Power => &[("W", 1.0), ("mW", 1e-3)],
            Dim::Voltage => &[("V", 1.0), ("mV", 1e-3)],
            Dim::Frequency => &[("Hz", 1.0), ("kHz", 1e3)],
            Dim::Ratio => &[],
        }
    }

    /// Value in SI of `text`, which is `"<number> <unit>"` or a bare number.
    pub fn parse(self, text: &str) -> Result<f64, String> {
        let text = text.trim();
        let split = text
            .find(|c: char| c.is_whitespace() || (c.is_alphabetic() && c != 'e' && c != 'E'))
            .unwrap_or(text.len());
        let (num, unit) = text.split_at(split);
        let value: f64 = num
            .trim()
            .parse()
            .map_err(|_| format!("`{}` is not a number followed by a unit", quoted(text)))?;
        let unit = unit.trim();
        if unit.is_empty() {
            return Ok(value);
        }
        match self.units().iter().find(|(u, _)| *u == unit) {
            Some((_, factor)) => Ok(value * factor),
            None => {
                let known: Vec<&str> = self.units().iter().map(|(u, _)| *u).collect();
                Err(format!(
                    "unit `{}` is not {}: expected {} (or one of: {})",
                    quoted(unit),
                    self.name(),
                    self.si(),
                    known.join(", ")
                ))
            }
        }
    }
}

/// `text` as an error message quotes it: whole up to 40 characters, else its first 40 and how
/// long it is (a value of half a megabyte is not echoed back).
fn quoted(text: &str) -> String {
    const SHOWN: usize = 40;
    match text.char_indices().nth(SHOWN) {
        None => text.to_string(),
        Some((at, _)) => format!("{}… ({} characters)", &text[..at], text.chars().count()),
    }
}

struct QuantityVisitor(Dim);

impl<'de> Visitor<'de> for QuantityVisitor {
    type Value = f64;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} as a number in {} or a string \"<number> <unit>\"",
            self.0.name(),
            self.0.si()
        )
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        self.0.parse(v).map_err(E::custom)
    }
}

/// Deserializes one quantity of dimension `dim` to SI.
pub fn quantity<'de, D: Deserializer<'de>>(d: D, dim: Dim) -> Result<f64, D::Error> {
    d.deserialize_any(QuantityVisitor(dim))
}

/// An array of exactly `N` quantities: a missing or an extra entry is an error, never dropped.
struct ArrayVisitor<const N: usize>(Dim);

impl<'de, const N: usize> Visitor<'de> for ArrayVisitor<N> {
    type Value = [f64; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if N == 2 {
            write!(f, "a pair [x, y] of {} in {}", self.0.name(), self.0.si())
        } else {
            write!(
                f,
                "an array of exactly {N} entries, each {} in {}",
                self.0.name(),
                self.0.si()
            )
        }
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
        let mut out = [0.0; N];
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = seq
                .next_element_seed(QuantitySeed(self.0))?
                .ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        let mut found = N;
        while seq.next_element::<de::IgnoredAny>()?.is_some() {
            found += 1;
        }
        if found > N {
            return Err(de::Error::invalid_length(found, &self));
        }
        Ok(out)
    }
}

struct QuantitySeed(Dim);

impl<'de> de::DeserializeSeed<'de> for QuantitySeed {
    type Value = f64;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<f64, D::Error> {
        quantity(d, self.0)
    }
}

/// Deserializes a pair `[x, y]` of quantities of dimension `dim` to SI.
pub fn pair<'de, D: Deserializer<'de>>(d: D, dim: Dim) -> Result<[f64; 2], D::Error> {
    array(d, dim)
}

/// Deserializes exactly `N` quantities of dimension `dim` to SI.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
    dim: Dim,
) -> Result<[f64; N], D::Error> {
    d.deserialize_seq(ArrayVisitor::<N>(dim))
}

/// Serde `deserialize_with` for four angles in rad (one per joint).
pub fn rad4<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
    array(d, Dim::Angle)
}

/// Serde `deserialize_with` for four angular rates in rad/s (one per joint).
pub fn rad_s4<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
    array(d, Dim::AngularRate)
}

macro_rules! field_fns {
    ($($name:ident => $dim:ident),* $(,)?) => {
        $(
            #[doc = concat!("Serde `deserialize_with` for a field of dimension [`Dim::", stringify!($dim), "`].")]
            pub fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
                quantity(d, Dim::$dim)
            }
        )*
    };
}

field_fns! {
    kg => Mass,
    m => Length,
    s => Time,
    kg_m2 => Inertia,
    n => Force,
    n_m => Torque,
    rad => Angle,
    rad_s => AngularRate,
    m_s => Speed,
    kg_s => MassFlow,
    pa => Pressure,
    j => Energy,
    w => Power,
    v => Voltage,
    hz => Frequency,
    ratio => Ratio,
}

/// Serde `deserialize_with` for `[x, y]` in m.
pub fn m2<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    pair(d, Dim::Length)
}

/// Serde `deserialize_with` for a dimensionless `[x, y]` (a direction).
pub fn ratio2<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    pair(d, Dim::Ratio)
}

/// Serde `deserialize_with` for `[x, y]` in m/s.
pub fn m_s2<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    pair(d, Dim::Speed)
}

/// Serde `deserialize_with` for `[x, y]` in m/s².
pub fn accel2<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    pair(d, Dim::Acceleration)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_units_and_rejects_wrong_dimension() {
        assert_eq!(Dim::Mass.parse("1500 g").unwrap(), 1.5);
        assert_eq!(Dim::Length.parse("2.5").unwrap(), 2.5);
        assert!((Dim::Angle.parse("180 deg").unwrap() - core::f64::consts::PI).abs() < 1e-15);
        assert_eq!(Dim::Pressure.parse("2 bar").unwrap(), 2e5);
        assert_eq!(Dim::MassFlow.parse("1.5e-3 kg/s").unwrap(), 1.5e-3);
        let e = Dim::Mass.parse("3 m").unwrap_err();
        assert!(e.contains("`m`") && e.contains("mass"), "{e}");
        assert!(Dim::Mass.parse("heavy").is_err());
    }

    /// A long value is quoted by its first 40 characters and its length, not echoed whole.
    #[test]
    fn a_long_value_is_quoted_short() {
        let e = Dim::Length.parse(&"z".repeat(100_000)).unwrap_err();
        assert_eq!(
            e,
            format!(
                "`{}… (100000 characters)` is not a number followed by a unit",
                "z".repeat(40)
            )
        );
        let exact = "é".repeat(40);
        let e = Dim::Length.parse(&exact).unwrap_err();
        assert_eq!(e, format!("`{exact}` is not a number followed by a unit"));
        let e = Dim::Mass
            .parse(&format!("1 {}", "ü".repeat(41)))
            .unwrap_err();
        assert!(
            e.starts_with(&format!("unit `{}… (41 characters)`", "ü".repeat(40))),
            "{e}"
        );
    }
}
