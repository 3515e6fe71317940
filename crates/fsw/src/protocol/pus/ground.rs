//! Ground side: the encoders of telecommands (functions, scheduling, raw packets for tests).

use super::*;

/// A telecommand owned by the ground: its bytes (at most [`TC_MAX_LEN`]).
pub type TcBytes = heapless::Vec<u8, TC_MAX_LEN>;

/// Who sends a telecommand and which success reports it asks for: its secondary header's
/// source ID and acknowledgement flags.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sender {
    /// Source ID.
    pub source: u16,
    /// Acknowledgement flags.
    pub ack: Ack,
}

impl Sender {
    /// The in-process ground station: every stage the flight software reports.
    pub const GROUND: Sender = Sender {
        source: GROUND_SOURCE,
        ack: Ack::STAGES,
    };
}

/// Ground side: the telecommand for `cmd` with sequence count `seq` (taken modulo 2¹⁴), from the
/// in-process ground station ([`Sender::GROUND`]).
pub fn encode_tc(seq: u16, cmd: &Command) -> TcBytes {
    encode_tc_from(Sender::GROUND, seq, cmd)
}

/// Ground side: the telecommand for `cmd` with sequence count `seq` from `sender`.
pub fn encode_tc_from(sender: Sender, seq: u16, cmd: &Command) -> TcBytes {
    let op = cmd.opcode();
    let args = cmd.encode_args();
    let n = op.spec().args_len();
    let mut app = [0u8; 1 + ARGS_LEN];
    let mut len = 0;
    if is_function(op) {
        app[0] = op as u8;
        len = 1;
    } else if is_counted(op) {
        // N: one structure or parameter.
        app[0] = 1;
        len = 1;
    }
    app[len..len + n].copy_from_slice(&args[..n]);
    len += n;
    encode_tc_raw_from(sender, FSW_APID, seq, tc_type(op), &app[..len])
}

/// Ground side, and tests: a telecommand of any APID and message type around `app_data`
/// (truncated to the longest a telecommand carries), from the in-process ground station.
pub fn encode_tc_raw(apid: u16, seq: u16, msg: MessageTypeId, app_data: &[u8]) -> TcBytes {
    encode_tc_raw_from(Sender::GROUND, apid, seq, msg, app_data)
}

/// [`encode_tc_raw`] from `sender`.
pub fn encode_tc_raw_from(
    sender: Sender,
    apid: u16,
    seq: u16,
    msg: MessageTypeId,
    app_data: &[u8],
) -> TcBytes {
    let app = &app_data[..app_data.len().min(TC_MAX_LEN - TC_MIN_LEN)];
    let mut out = TcBytes::new();
    let _ = out.extend_from_slice(&encode_uplink_from(sender, apid, seq, msg, app));
    out
}

/// A telecommand as the uplink carries it: at most [`UPLINK_MAX_LEN`] bytes.
pub type UplinkBytes = heapless::Vec<u8, UPLINK_MAX_LEN>;

/// Ground side, and tests: a telecommand of any APID and message type around `app_data`
/// (truncated to the longest the uplink carries).
pub fn encode_uplink_raw(apid: u16, seq: u16, msg: MessageTypeId, app_data: &[u8]) -> UplinkBytes {
    encode_uplink_from(Sender::GROUND, apid, seq, msg, app_data)
}

/// [`encode_uplink_raw`] from `sender`.
pub fn encode_uplink_from(
    sender: Sender,
    apid: u16,
    seq: u16,
    msg: MessageTypeId,
    app_data: &[u8],
) -> UplinkBytes {
    let app = &app_data[..app_data.len().min(UPLINK_MAX_LEN - TC_MIN_LEN)];
    let sp = SpHeader::new_for_unseg_tc(u11::new(apid & 0x7FF), u14::new(seq & 0x3FFF), 0);
    let ack = AckFlags::new_with_raw_value(u4::new(sender.ack.0 & 0x0F));
    let tc = PusTcCreator::new(
        sp,
        PusTcSecondaryHeader::new(msg, ack, sender.source),
        app,
        CreatorConfig::default(),
    );
    let mut buf = [0u8; UPLINK_MAX_LEN];
    let n = tc.write_to_slice(&mut buf).unwrap_or(0);
    let mut out = UplinkBytes::new();
    let _ = out.extend_from_slice(&buf[..n]);
    out
}

/// Ground side: TC(11,`subtype`) without data: 1 enable release, 2 disable release, 3 reset.
pub fn encode_schedule(seq: u16, subtype: u8) -> TcBytes {
    encode_tc_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, subtype),
        &[],
    )
}

/// Bytes one activity takes in a TC(11,4): its release time (P-field and CUC 4+4) and its
/// packet.
pub const fn activity_len(packet: &[u8]) -> usize {
    RELEASE_TIME_MAX_LEN + packet.len()
}

/// Ground side: TC(11,4) inserting `activities` (release time on the flight clock, telecommand
/// packet) in order into [`SUB_SCHEDULE`], each release time as on-board time (`origin`, the
/// run's) with its P-field ([`OBT_PFIELD`]); `None` when they do not fit one packet
/// ([`INSERT_MAX`], [`UPLINK_MAX_LEN`]) or there are none. The flight software checks what it
/// carries; this only lays it out.
pub fn encode_insert(
    seq: u16,
    origin: TimeOrigin,
    activities: &[(Instant, &[u8])],
) -> Option<UplinkBytes> {
    if activities.is_empty() || activities.len() > INSERT_MAX {
        return None;
    }
    let mut app = heapless::Vec::<u8, { UPLINK_MAX_LEN - TC_MIN_LEN }>::new();
    app.push(SUB_SCHEDULE).ok()?;
    app.push(activities.len() as u8).ok()?;
    for (t, p) in activities {
        app.extend_from_slice(&OBT_PFIELD).ok()?;
        app.extend_from_slice(&cuc(origin.obt(*t))).ok()?;
        app.extend_from_slice(p).ok()?;
    }
    Some(encode_uplink_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, 4),
        &app,
    ))
}

/// Ground side: TC(11,5) deleting the activities of `requests`; `None` when there are none or
/// more than the schedule holds.
pub fn encode_delete(seq: u16, requests: &[RequestId]) -> Option<UplinkBytes> {
    if requests.is_empty() || requests.len() > crate::dict::capacity::SCHEDULE_CAPACITY {
        return None;
    }
    let mut app = heapless::Vec::<u8, { UPLINK_MAX_LEN - TC_MIN_LEN }>::new();
    app.push(requests.len() as u8).ok()?;
    for r in requests {
        app.extend_from_slice(&r.0.to_be_bytes()).ok()?;
    }
    Some(encode_uplink_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, 5),
        &app,
    ))
}
