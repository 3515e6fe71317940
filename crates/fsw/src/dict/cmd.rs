//! Ground commands: the command dictionary and its argument codec.
//!
//! Every command is one entry of the table in `commands!` below: its doc comment, opcode, name,
//! the modes it is allowed in, and its arguments, each with its Rust type, how it travels
//! ([`ArgKind`]: wire form and range), its SI unit and its doc comment. The table generates
//! [`Opcode`], [`Command`] (one variant per command, one field per argument), the dictionary
//! the ground reads ([`SPECS`], [`CommandSpec`], [`ArgSpec`]), the argument codec
//! ([`Command::encode_args`], [`decode_args`]), the mode check ([`Command::allowed_in`]) and the
//! argument text ([`Command::args_text`]). What a command does is its arm in
//! the executive's `execute`; a command added to the table without one does not compile.
//!
//! # Argument field
//!
//! Arguments are packed in table order from byte 0, most significant octet first (as PUS-C's
//! types are), each in its wire form
//! ([`ArgKind::width`] bytes); the bytes after the last argument must be zero. The field is
//! [`ARGS_LEN`] bytes at most. The packet around it is the PUS protocol's business.
//!
//! # Validation order of an argument field
//!
//! opcode → each argument in table order: a known code (mode, parameter, flag), finite, within
//! its range → unused bytes zero. The first failure is the reason, naming the argument. Ranges
//! are compared in the link's own precision (f32, or whole counts rounded from the SI limits),
//! so a limit itself can be sent. Mode transitions and parameter bounds are checked again where
//! they are applied ([`crate::dict::mode::ModeManager::command`], [`crate::dict::params::Params::set`]).

use core::fmt;

use crate::base::hw::{GRIPPER_COUNT, Pose2, quantize_signed};
use crate::dict::mode::{Mode, ModeReject, ModeSet};
use crate::dict::params::{ParamError, ParamId, Params};

/// Longest argument field of any command (bytes).
pub const ARGS_LEN: usize = 10;
/// Most arguments of any command.
pub const MAX_ARGS: usize = 4;

/// Largest station-point coordinate accepted (m), from the table's centre: the 12 ft table's
/// half-length with margin.
pub const STATION_LIMIT_M: f64 = 2.0;
/// Heading resolution of the station point and of an object move's rotation (rad per count).
pub const THETA_RAD_PER_COUNT: f64 = 1e-4;
/// Resolution of an object move's dx and dy on the link (m per count).
pub const OBJECT_MOVE_M_PER_COUNT: f64 = 1e-4;
/// Resolution of an object move's duration on the link (s per count).
pub const OBJECT_MOVE_S_PER_COUNT: f64 = 0.01;
/// Largest |dx| and |dy| of one object move (m).
pub const OBJECT_MOVE_MAX_M: f64 = 0.15;
/// Largest |dθ| of one object move (rad).
pub const OBJECT_MOVE_MAX_RAD: f64 = 0.5;
/// Shortest object move (s).
pub const OBJECT_MOVE_MIN_S: f64 = 1.0;
/// Longest object move (s).
pub const OBJECT_MOVE_MAX_S: f64 = 60.0;
/// Resolution of a housekeeping interval on the link (s per count): the slow cycle.
pub const HK_INTERVAL_S_PER_COUNT: f64 = 0.1;

/// How a real-valued argument travels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RealWire {
    /// An f32 in the argument's SI unit.
    F32,
    /// Signed 16-bit counts of `per_count` SI units (rounded to the nearest, saturating).
    I16 {
        /// SI units per count.
        per_count: f64,
    },
    /// Unsigned 16-bit counts of `per_count` SI units (rounded to the nearest, saturating).
    U16 {
        /// SI units per count.
        per_count: f64,
    },
}

/// The values a real-valued argument may take (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// `min ≤ v ≤ max`.
    Fixed {
        /// Smallest accepted.
        min: f64,
        /// Largest accepted.
        max: f64,
    },
    /// `min ≤ v ≤` the live value of parameter `max`.
    UpToParam {
        /// Smallest accepted.
        min: f64,
        /// The parameter that holds the largest accepted.
        max: ParamId,
    },
    /// Within the bounds of the parameter named by the command's [`ArgKind::Param`] argument.
    OfParam,
}

impl Range {
    /// `-limit ≤ v ≤ limit`.
    pub const fn symmetric(limit: f64) -> Range {
        Range::Fixed {
            min: -limit,
            max: limit,
        }
    }

    /// The bounds now, given the live parameters and the command's parameter argument.
    pub fn bounds(&self, params: &Params, param: Option<ParamId>) -> Option<(f64, f64)> {
        match *self {
            Range::Fixed { min, max } => Some((min, max)),
            Range::UpToParam { min, max } => Some((min, params.get(max))),
            Range::OfParam => param.map(|p| (p.spec().min, p.spec().max)),
        }
    }
}

/// What an argument is and how it travels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArgKind {
    /// A real number in its SI unit.
    Real {
        /// Wire form.
        wire: RealWire,
        /// Accepted values.
        range: Range,
    },
    /// A mode, by its number (one byte).
    Mode,
    /// A parameter, by its id (two bytes).
    Param,
    /// An index `0 ≤ i < count` (one byte).
    Index {
        /// How many there are.
        count: u8,
    },
    /// Yes or no (one byte, 1 or 0).
    Flag,
}

impl ArgKind {
    /// A real number sent as an f32.
    pub const fn f32(range: Range) -> ArgKind {
        ArgKind::Real {
            wire: RealWire::F32,
            range,
        }
    }

    /// A real number sent as signed counts of `per_count`.
    pub const fn i16(per_count: f64, range: Range) -> ArgKind {
        ArgKind::Real {
            wire: RealWire::I16 { per_count },
            range,
        }
    }

    /// A real number sent as unsigned counts of `per_count`.
    pub const fn u16(per_count: f64, range: Range) -> ArgKind {
        ArgKind::Real {
            wire: RealWire::U16 { per_count },
            range,
        }
    }

    /// Bytes it takes in the argument field.
    pub const fn width(&self) -> usize {
        match self {
            ArgKind::Real {
                wire: RealWire::F32,
                ..
            } => 4,
            ArgKind::Real { .. } | ArgKind::Param => 2,
            ArgKind::Mode | ArgKind::Index { .. } | ArgKind::Flag => 1,
        }
    }

    /// Reads and checks one argument; `param` is the command's parameter argument, if read.
    fn decode(
        &self,
        b: &[u8],
        params: &Params,
        param: Option<ParamId>,
    ) -> Result<ArgValue, ArgError> {
        let byte = |i: usize| b.get(i).copied().unwrap_or(0);
        let u16_at = || u16::from_be_bytes([byte(0), byte(1)]);
        match *self {
            ArgKind::Mode => Mode::from_u8(byte(0))
                .map(ArgValue::Mode)
                .ok_or(ArgError::Unknown),
            ArgKind::Param => ParamId::from_u16(u16_at())
                .map(ArgValue::Param)
                .ok_or(ArgError::Unknown),
            ArgKind::Index { count } => {
                if byte(0) < count {
                    Ok(ArgValue::Index(byte(0)))
                } else {
                    Err(ArgError::OutOfRange)
                }
            }
            ArgKind::Flag => match byte(0) {
                0 => Ok(ArgValue::Flag(false)),
                1 => Ok(ArgValue::Flag(true)),
                _ => Err(ArgError::Unknown),
            },
            ArgKind::Real { wire, range } => {
                let (lo, hi) = range.bounds(params, param).ok_or(ArgError::OutOfRange)?;
                match wire {
                    RealWire::F32 => {
                        let v = f32::from_be_bytes([byte(0), byte(1), byte(2), byte(3)]);
                        if !v.is_finite() {
                            return Err(ArgError::NotFinite);
                        }
                        // Compared in the packet's precision so that a bound f32 does not
                        // represent exactly can be sent; the value is then held inside the f64
                        // bounds.
                        if v < lo as f32 || v > hi as f32 {
                            return Err(ArgError::OutOfRange);
                        }
                        Ok(ArgValue::Real(crate::base::num::clamp(
                            f64::from(v),
                            lo,
                            hi,
                        )))
                    }
                    RealWire::I16 { per_count } => {
                        let c = f64::from(i16::from_be_bytes([byte(0), byte(1)]));
                        counts_in_range(c, lo, hi, per_count)
                    }
                    RealWire::U16 { per_count } => {
                        counts_in_range(f64::from(u16_at()), lo, hi, per_count)
                    }
                }
            }
        }
    }

    /// Writes one argument; a value of the wrong kind writes zeros (the table's types and kinds
    /// agree, which a test checks for every command).
    fn encode(&self, v: ArgValue, out: &mut [u8]) {
        let mut b = [0u8; 4];
        match (*self, v) {
            (ArgKind::Mode, ArgValue::Mode(m)) => b[0] = m as u8,
            (ArgKind::Param, ArgValue::Param(p)) => {
                b[..2].copy_from_slice(&(p as u16).to_be_bytes())
            }
            (ArgKind::Index { .. }, ArgValue::Index(i)) => b[0] = i,
            (ArgKind::Flag, ArgValue::Flag(f)) => b[0] = u8::from(f),
            (ArgKind::Real { wire, .. }, ArgValue::Real(x)) => match wire {
                RealWire::F32 => b.copy_from_slice(&(x as f32).to_be_bytes()),
                RealWire::I16 { per_count } => {
                    b[..2].copy_from_slice(&quantize_signed(x / per_count).to_be_bytes())
                }
                RealWire::U16 { per_count } => {
                    b[..2].copy_from_slice(&quantize_unsigned(x / per_count).to_be_bytes())
                }
            },
            _ => {}
        }
        for (o, x) in out.iter_mut().zip(b.iter().take(self.width())) {
            *o = *x;
        }
    }
}

/// Accepts `counts` of `per_count` when inside [lo, hi] rounded to whole counts (so the limit
/// itself can be sent and a value past it cannot sneak in by rounding).
fn counts_in_range(counts: f64, lo: f64, hi: f64, per_count: f64) -> Result<ArgValue, ArgError> {
    let (lo_c, hi_c) = (libm::round(lo / per_count), libm::round(hi / per_count));
    if counts < lo_c || counts > hi_c {
        Err(ArgError::OutOfRange)
    } else {
        Ok(ArgValue::Real(counts * per_count))
    }
}

/// Rounds to the nearest count and clamps to `u16`; NaN gives 0.
fn quantize_unsigned(counts: f64) -> u16 {
    // `as` saturates (negatives and NaN to 0) and truncates toward zero.
    (counts + 0.5) as u16
}

/// One argument's entry in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArgSpec {
    /// Name, as the ground writes it (`dx`).
    pub name: &'static str,
    /// SI unit of a real number (empty otherwise, and for a parameter's value, which is in the
    /// parameter's unit).
    pub unit: &'static str,
    /// What it is and how it travels.
    pub kind: ArgKind,
    /// What it means (the table's doc comment).
    pub description: &'static str,
}

impl ArgSpec {
    /// Its range as text for people (`±0.15 m`, `1 to 60 s`, `0 N to SqueezeMax`, `0 to 1`),
    /// `None` for an argument that is a name or a flag.
    pub fn range_text(&self) -> Option<impl fmt::Display + '_> {
        match self.kind {
            ArgKind::Real { range, .. } => Some(RangeText {
                range: Some(range),
                count: 0,
                unit: self.unit,
            }),
            ArgKind::Index { count } => Some(RangeText {
                range: None,
                count,
                unit: "",
            }),
            _ => None,
        }
    }
}

struct RangeText {
    range: Option<Range>,
    count: u8,
    unit: &'static str,
}

impl fmt::Display for RangeText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let u = self.unit;
        let sp = if u.is_empty() { "" } else { " " };
        match self.range {
            None => write!(f, "0 to {}", self.count.saturating_sub(1)),
            Some(Range::Fixed { min, max }) if min == -max => write!(f, "±{max}{sp}{u}"),
            Some(Range::Fixed { min, max }) => write!(f, "{min} to {max}{sp}{u}"),
            Some(Range::UpToParam { min, max }) => {
                write!(f, "{min}{sp}{u} to the value of parameter {max}")
            }
            Some(Range::OfParam) => write!(f, "the parameter's bounds"),
        }
    }
}

/// One command's entry in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandSpec {
    /// Opcode.
    pub opcode: Opcode,
    /// Name, as the ground writes it (`move_object`).
    pub name: &'static str,
    /// What it does (the table's doc comment).
    pub description: &'static str,
    /// Its PUS service and subtype on the uplink (service 8, subtype 1 is a function, its
    /// opcode first in the application data).
    pub pus: (u8, u8),
    /// The component that handles it.
    pub owner: Owner,
    /// Where it may be executed.
    pub modes: ModeSet,
    /// Its arguments, in wire order.
    pub args: &'static [ArgSpec],
}

/// The component a command is routed to, which handles it (the dispatcher only routes, checks
/// and reports).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Owner {
    /// The mode manager.
    Modes,
    /// The parameter table (with what is built from it).
    Parameters,
    /// Guidance, navigation and control.
    Gnc,
    /// The gripper manager.
    Grippers,
    /// Fault detection, isolation and recovery.
    Fdir,
    /// The rate-group scheduler.
    Scheduler,
    /// The housekeeping service: reports, their schedule, the link test.
    Housekeeping,
}

impl CommandSpec {
    /// Bytes its arguments take.
    pub const fn args_len(&self) -> usize {
        let (mut n, mut rest) = (0, self.args);
        while let [first, tail @ ..] = rest {
            n += first.kind.width();
            rest = tail;
        }
        n
    }

    /// The command called `name`.
    pub fn by_name(name: &str) -> Option<&'static CommandSpec> {
        SPECS.iter().copied().find(|s| s.name == name)
    }
}

/// A typed argument value, between the wire and a [`Command`]'s fields.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArgValue {
    /// A real number (SI units).
    Real(f64),
    /// A mode.
    Mode(Mode),
    /// A parameter.
    Param(ParamId),
    /// An index.
    Index(u8),
    /// A flag.
    Flag(bool),
}

impl fmt::Display for ArgValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ArgValue::Real(x) => write!(f, "{x}"),
            ArgValue::Mode(m) => write!(f, "{m}"),
            ArgValue::Param(p) => write!(f, "{p}"),
            ArgValue::Index(i) => write!(f, "{i}"),
            ArgValue::Flag(b) => write!(f, "{b}"),
        }
    }
}

/// The Rust types a command's fields may have, to and from [`ArgValue`].
pub trait Arg: Copy {
    /// As a typed value.
    fn into_value(self) -> ArgValue;
    /// From a typed value of its own kind.
    fn from_value(v: ArgValue) -> Option<Self>;
}

macro_rules! arg_types {
    ($($t:ty => $variant:ident),* $(,)?) => {$(
        impl Arg for $t {
            fn into_value(self) -> ArgValue {
                ArgValue::$variant(self)
            }
            fn from_value(v: ArgValue) -> Option<Self> {
                match v {
                    ArgValue::$variant(x) => Some(x),
                    _ => None,
                }
            }
        }
    )*};
}

arg_types!(f64 => Real, Mode => Mode, ParamId => Param, u8 => Index, bool => Flag);

/// A command's arguments as typed values.
pub type ArgValues = heapless::Vec<ArgValue, MAX_ARGS>;

macro_rules! commands {
    ($(
        $(#[doc = $doc:literal])*
        $name:ident = $op:literal, $text:literal, pus: ($svc:literal, $sub:literal), owner: $owner:ident, modes: $modes:expr, {
            $( $(#[doc = $adoc:literal])* $arg:ident: $ty:ty = $kind:expr, $unit:literal; )*
        };
    )*) => {
        /// Command opcodes. The discriminant is the opcode byte.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum Opcode {
            $( $(#[doc = $doc])* $name = $op, )*
        }

        /// A command with its typed arguments (SI units).
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum Command {
            $( $(#[doc = $doc])* $name { $( $(#[doc = $adoc])* $arg: $ty, )* }, )*
        }

        impl Opcode {
            /// Every opcode, in table order.
            pub const ALL: &'static [Opcode] = &[$(Opcode::$name,)*];

            /// The opcode for its byte.
            pub const fn from_u8(v: u8) -> Option<Opcode> {
                match v {
                    $( $op => Some(Opcode::$name), )*
                    _ => None,
                }
            }

            /// Its dictionary entry.
            pub const fn spec(self) -> &'static CommandSpec {
                match self {
                    $( Opcode::$name => {
                        const SPEC: CommandSpec = CommandSpec {
                            opcode: Opcode::$name,
                            name: $text,
                            description: concat!($($doc),*),
                            pus: ($svc, $sub),
                            owner: Owner::$owner,
                            modes: $modes,
                            args: &[$( ArgSpec {
                                name: stringify!($arg),
                                unit: $unit,
                                kind: $kind,
                                description: concat!($($adoc),*),
                            }, )*],
                        };
                        const _: () = assert!(SPEC.args_len() <= ARGS_LEN);
                        const _: () = assert!(SPEC.args.len() <= MAX_ARGS);
                        &SPEC
                    } )*
                }
            }
        }

        impl Command {
            /// This command's opcode.
            pub const fn opcode(&self) -> Opcode {
                match self {
                    $( Command::$name { .. } => Opcode::$name, )*
                }
            }

            /// Its arguments as typed values, in table order.
            pub fn values(&self) -> ArgValues {
                #[allow(unused_mut)]
                let mut v = ArgValues::new();
                match *self {
                    $( Command::$name { $($arg),* } => {
                        // MAX_ARGS holds every command's arguments (asserted with the table).
                        $( let _ = v.push(Arg::into_value($arg)); )*
                    } )*
                }
                v
            }

            /// The command `opcode` with `values` in table order; `None` if they do not fit its
            /// arguments.
            pub fn from_values(opcode: Opcode, values: &[ArgValue]) -> Option<Command> {
                #[allow(unused_mut, unused_variables)]
                let mut it = values.iter().copied();
                let c = match opcode {
                    $( Opcode::$name => Command::$name {
                        $( $arg: <$ty as Arg>::from_value(it.next()?)?, )*
                    }, )*
                };
                match it.next() {
                    None => Some(c),
                    Some(_) => None,
                }
            }
        }

        /// The command dictionary, in table order.
        pub const SPECS: &[&CommandSpec] = &[$(Opcode::$name.spec(),)*];
    };
}

// The dictionary itself: one entry a command (dict/cmd/table.rs).
mod table;

pub use table::*;

/// A relative move of the object held in TwoArmCarry (what [`Command::MoveObject`] carries).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectMove {
    /// Displacement along the base's x axis (m).
    pub dx: f64,
    /// Displacement along the base's y axis (m).
    pub dy: f64,
    /// Rotation of the object (rad).
    pub dtheta: f64,
    /// Time the minimum-jerk path takes (s).
    pub duration: f64,
}

impl Opcode {
    /// Its name (`move_object`).
    pub const fn name(self) -> &'static str {
        self.spec().name
    }
}

impl fmt::Display for Opcode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Command {
    /// Sets the station point to `p` (table frame).
    pub const fn set_station_point(p: Pose2) -> Command {
        Command::SetStationPoint {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }

    /// Moves the carried object by `m`.
    pub const fn move_object(m: ObjectMove) -> Command {
        Command::MoveObject {
            dx: m.dx,
            dy: m.dy,
            dtheta: m.dtheta,
            duration: m.duration,
        }
    }

    /// Its dictionary entry.
    pub const fn spec(&self) -> &'static CommandSpec {
        self.opcode().spec()
    }

    /// Its name (`move_object`).
    pub const fn name(&self) -> &'static str {
        self.spec().name
    }

    /// The component that handles it.
    pub const fn owner(&self) -> Owner {
        self.spec().owner
    }

    /// Whether it may be executed in mode `m`.
    pub const fn allowed_in(&self, m: Mode) -> bool {
        self.spec().modes.contains(m)
    }

    /// Its argument field: the arguments in wire form, then zeros.
    pub fn encode_args(&self) -> [u8; ARGS_LEN] {
        let mut out = [0u8; ARGS_LEN];
        let mut at = 0;
        for (a, v) in self.spec().args.iter().zip(self.values()) {
            let w = a.kind.width();
            if let Some(field) = out.get_mut(at..at + w) {
                a.kind.encode(v, field);
            }
            at += w;
        }
        out
    }

    /// Ground side: whether the flight software would accept these arguments (under `params`),
    /// judged on the values as the link carries them. Non-finite values are refused before
    /// encoding, since counts would carry NaN as 0.
    pub fn check(&self, params: &Params) -> Result<(), Reject> {
        let op = self.opcode();
        for (i, v) in self.values().iter().enumerate() {
            if let ArgValue::Real(x) = v
                && !x.is_finite()
            {
                return Err(Reject::BadArgument {
                    arg: ArgRef {
                        opcode: op,
                        index: i as u8,
                    },
                    why: ArgError::NotFinite,
                });
            }
        }
        decode_args(op as u8, &self.encode_args(), params).map(|_| ())
    }

    /// Its arguments as text with their units, as the link carries them: `x=0.7 m y=0.5 m
    /// theta=0.3000 rad` (f32 values at their shortest, counts at their resolution).
    pub fn args_text(&self) -> impl fmt::Display + '_ {
        ArgsText(self)
    }
}

struct ArgsText<'a>(&'a Command);

impl fmt::Display for ArgsText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let values = self.0.values();
        let param = values.iter().find_map(|v| match v {
            ArgValue::Param(p) => Some(*p),
            _ => None,
        });
        for (i, (a, v)) in self.0.spec().args.iter().zip(values.iter()).enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{}=", a.name)?;
            let unit = match a.kind {
                ArgKind::Real {
                    range: Range::OfParam,
                    ..
                } => param.map_or("", |p| p.spec().unit),
                _ => a.unit,
            };
            match (a.kind, v) {
                (ArgKind::Real { wire, .. }, ArgValue::Real(x)) => match wire {
                    RealWire::F32 => write!(f, "{}", *x as f32)?,
                    RealWire::I16 { per_count } | RealWire::U16 { per_count } => {
                        let digits = decimals(per_count);
                        write!(f, "{x:.digits$}")?
                    }
                },
                _ => write!(f, "{v}")?,
            }
            if !unit.is_empty() {
                write!(f, " {unit}")?;
            }
        }
        Ok(())
    }
}

/// Decimal places that show a resolution of `per_count` (0.01 → 2).
fn decimals(per_count: f64) -> usize {
    let mut d = 0;
    let mut p = per_count;
    while p < 0.999 && d < 9 {
        p *= 10.0;
        d += 1;
    }
    d
}

/// Decodes the argument field `args` of `opcode`, checking every argument's range (a parameter's
/// value against its bounds, the squeeze against the live [`ParamId::SqueezeMax`]).
pub fn decode_args(opcode: u8, args: &[u8], params: &Params) -> Result<Command, Reject> {
    let op = Opcode::from_u8(opcode).ok_or(Reject::UnknownOpcode(opcode))?;
    let spec = op.spec();
    let mut values = ArgValues::new();
    let mut param = None;
    let mut at = 0;
    for (i, a) in spec.args.iter().enumerate() {
        let w = a.kind.width();
        let field = args.get(at..at + w).ok_or(Reject::ArgsTooShort {
            len: args.len() as u8,
        })?;
        let v = a
            .kind
            .decode(field, params, param)
            .map_err(|why| Reject::BadArgument {
                arg: ArgRef {
                    opcode: op,
                    index: i as u8,
                },
                why,
            })?;
        if let ArgValue::Param(p) = v {
            param = Some(p);
        }
        let _ = values.push(v);
        at += w;
    }
    if args
        .get(at..)
        .is_some_and(|rest| rest.iter().any(|b| *b != 0))
    {
        return Err(Reject::UnusedArgsNonZero);
    }
    // The table's kinds decode to its fields' types (a test checks every command).
    Command::from_values(op, &values).ok_or(Reject::UnknownOpcode(opcode))
}

mod reject;

pub use reject::*;

#[cfg(test)]
mod tests;
