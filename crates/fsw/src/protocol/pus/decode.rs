//! Ground side: the decoder of telemetry packets with the dictionaries.

use super::*;

/// What a telemetry packet reports (ground side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Report {
    /// A stage of a telecommand's verification; `Err` for a failure with its reason.
    Verification {
        /// Which telecommand.
        request: RequestId,
        /// Which stage.
        stage: Stage,
        /// Success, or the failure's reason.
        result: Result<(), Reject>,
    },
    /// A housekeeping structure's values.
    Housekeeping {
        /// Its structure.
        sid: u8,
        /// Its points' values in structure order, as the link carries them; the rest zero.
        values: [f64; MAX_HK_POINTS],
    },
    /// An event.
    Event(Event),
    /// The answer to an are-you-alive.
    Alive,
    /// A time report (TM(9,2)): the on-board time when it was generated, for the ground to
    /// correlate with its own clock.
    Time {
        /// The generation rate's exponent: a report every 2ⁿ slow cycles.
        rate_exponent: u8,
        /// The on-board time it carries (ns of TAI since [`MISSION_EPOCH`]).
        obt: Instant,
        /// Its time reference status.
        status: u8,
    },
    /// A parameter's value.
    Parameter {
        /// Which.
        param: ParamId,
        /// Its value, in its unit.
        value: f64,
    },
}

/// Most points in one housekeeping structure.
pub const MAX_HK_POINTS: usize = 16;

/// A telemetry packet read back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tm {
    /// Its sequence count.
    pub seq: u16,
    /// Its message type counter: packets of its message type to its destination before it,
    /// modulo 2¹⁶.
    pub counter: u16,
    /// Its destination ID.
    pub dest: u16,
    /// Its timestamp on the flight clock (its on-board time less the run's [`TimeOrigin`]).
    pub time: Instant,
    /// Its timestamp: on-board time (ns of TAI since [`MISSION_EPOCH`]).
    pub obt: Instant,
    /// What it says.
    pub report: Report,
}

/// Why a telemetry packet could not be read (ground side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TmError {
    /// Not the length its header declares, or shorter than any telemetry packet.
    Length(usize),
    /// The CRC does not match.
    BadCrc,
    /// Not a PUS-C telemetry packet of an unsegmented sequence.
    BadHeader,
    /// Another application's packet.
    WrongApid(u16),
    /// A service or subtype the flight software does not send.
    UnknownService(u8, u8),
    /// The source data do not decode with the dictionaries.
    BadData(u8, u8),
    /// Stamped before the flight clock's zero: not this run's packet.
    BeforeOrigin,
}

impl core::fmt::Display for TmError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            TmError::Length(n) => write!(
                f,
                "a telemetry packet of {n} bytes is not the length its header declares"
            ),
            TmError::BadCrc => write!(f, "the telemetry packet's CRC does not match"),
            TmError::BadHeader => write!(f, "not a PUS-C telemetry packet"),
            TmError::WrongApid(a) => write!(f, "APID {a} is not the flight software's"),
            TmError::UnknownService(s, t) => write!(f, "no telemetry of service {s},{t}"),
            TmError::BadData(s, t) => write!(f, "the data of a {s},{t} report do not decode"),
            TmError::BeforeOrigin => write!(
                f,
                "the packet's on-board time is before the run's flight clock started"
            ),
        }
    }
}

impl core::error::Error for TmError {}

/// Ground side: reads a telemetry packet with the dictionaries; its on-board time goes back to
/// the flight clock through `origin` (the run's, from its configuration).
pub fn decode_tm(bytes: &[u8], origin: TimeOrigin) -> Result<Tm, TmError> {
    let n = bytes.len();
    if n < TM_MIN_LEN
        || usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + PRIMARY_LEN + 1 != n
    {
        return Err(TmError::Length(n));
    }
    let tm = PusTmReader::new(bytes, TIMESTAMP_LEN).map_err(|e| match e {
        PusError::ChecksumFailure(_) => TmError::BadCrc,
        PusError::VersionNotSupported(_) => TmError::BadHeader,
        _ => TmError::Length(n),
    })?;
    if bytes[0] >> 5 != 0
        || tm.packet_type() != PacketType::Tm
        || !tm.sec_header_flag()
        || tm.sequence_flags() != SequenceFlags::Unsegmented
        || bytes[PRIMARY_LEN] >> 4 != 2
    {
        return Err(TmError::BadHeader);
    }
    let apid = tm.apid().value();
    if apid != FSW_APID {
        return Err(TmError::WrongApid(apid));
    }
    let (s, st) = (tm.service_type_id(), tm.message_subtype_id());
    let d = tm.source_data();
    let bad = TmError::BadData(s, st);
    let obt = from_cuc(tm.timestamp());
    let time = origin.flight(obt).ok_or(TmError::BeforeOrigin)?;
    let report = match (s, st) {
        (service::VERIFICATION, 1 | 2 | 3 | 4 | 7 | 8) => {
            let request = RequestId(u32::from_be_bytes(
                d.get(..4).ok_or(bad)?.try_into().map_err(|_| bad)?,
            ));
            let stage = match st {
                1 | 2 => Stage::Accepted,
                3 | 4 => Stage::Started,
                _ => Stage::Completed,
            };
            let result = if st % 2 == 1 {
                if d.len() != 4 {
                    return Err(bad);
                }
                Ok(())
            } else {
                let r: &[u8; REJECT_LEN] = d.get(4..).ok_or(bad)?.try_into().map_err(|_| bad)?;
                Err(Reject::decode(r).ok_or(bad)?)
            };
            Report::Verification {
                request,
                stage,
                result,
            }
        }
        (service::HOUSEKEEPING, 25) => {
            let sid = *d.first().ok_or(bad)?;
            let s = HK_STRUCTURES.get(usize::from(sid)).ok_or(bad)?;
            if d.len() != s.data_len() {
                return Err(bad);
            }
            let mut values = [0.0; MAX_HK_POINTS];
            let mut at = 1;
            for (v, p) in values.iter_mut().zip(s.points) {
                let k = p.spec().kind;
                *v = k.get(&d[at..at + k.width()]);
                at += k.width();
            }
            Report::Housekeeping { sid, values }
        }
        (service::EVENT, 1..=4) => {
            if d.len() != 1 + EVENT_ARGS_LEN + 2 {
                return Err(bad);
            }
            let id = EventId::from_u8(d[0]).ok_or(bad)?;
            if event_subtype(id.severity()) != st {
                return Err(bad);
            }
            let args: &[u8; EVENT_ARGS_LEN] =
                d[1..1 + EVENT_ARGS_LEN].try_into().map_err(|_| bad)?;
            Report::Event(Event {
                time,
                args: EventArgs::decode(id, args).ok_or(bad)?,
                suppressed: u16::from_be_bytes([d[1 + EVENT_ARGS_LEN], d[2 + EVENT_ARGS_LEN]]),
            })
        }
        (service::TEST, 2) => {
            if !d.is_empty() {
                return Err(bad);
            }
            Report::Alive
        }
        (service::PARAMETER, 2) => {
            // N = 1: the flight software reports one parameter per request.
            if d.len() != PARAM_REPORT_LEN || d[0] != 1 {
                return Err(bad);
            }
            let param = ParamId::from_u16(u16::from_be_bytes([d[1], d[2]])).ok_or(bad)?;
            let mut v = [0u8; 8];
            v.copy_from_slice(&d[3..]);
            Report::Parameter {
                param,
                value: f64::from_be_bytes(v),
            }
        }
        (service::TIME, 2) => {
            let [rate_exponent, p1, p2, t @ .., status] = d else {
                return Err(bad);
            };
            if [*p1, *p2] != OBT_PFIELD || t.len() != TIMESTAMP_LEN {
                return Err(bad);
            }
            Report::Time {
                rate_exponent: *rate_exponent,
                obt: from_cuc(t),
                status: *status,
            }
        }
        _ => return Err(TmError::UnknownService(s, st)),
    };
    Ok(Tm {
        seq: tm.seq_count().value(),
        // The TM secondary header: version and time reference, service, subtype, message type
        // counter, destination ID, time.
        counter: u16::from_be_bytes([bytes[PRIMARY_LEN + 3], bytes[PRIMARY_LEN + 4]]),
        dest: u16::from_be_bytes([bytes[PRIMARY_LEN + 5], bytes[PRIMARY_LEN + 6]]),
        time,
        obt,
        report,
    })
}
