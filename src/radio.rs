//! The radio's far end for a ground system outside this process (`fsw-sim --ground`), and the
//! record of the raw packets (`--packets DIR`).
//!
//! Every telemetry packet the in-process ground station receives (after the scenario's link
//! model: latency, loss, bit errors) also leaves through the endpoint; every telecommand that
//! arrives there goes onto the uplink through the same link model, beside the scenario's own.
//!
//! - `udp[:TM_ADDR,TC_ADDR]`: each telemetry packet one datagram sent to `TM_ADDR` (default
//!   127.0.0.1:10015); each datagram received on `TC_ADDR` (default 127.0.0.1:10025) one
//!   telecommand.
//! - `tcp[:TM_ADDR,TC_ADDR]`: listens on both (same defaults) for one ground client each;
//!   packets back to back, delimited by their primary header's length, as Yamcs's TCP links
//!   read and write them.
//!
//! The endpoint carries bare space packets, with no frame, no authentication and no
//! retransmission protocol: it is for development and for a ground system on the same machine,
//! and can be named so (`udp-insecure`, `tcp-insecure`). The scenario's own link can be the
//! secured one meanwhile ([`crate::spacelink`], `ground_link.space_link = "frames"`).
//!
//! What arrives is untrusted: a datagram or framed packet shorter than a telecommand's headers
//! or longer than the uplink carries is dropped and counted, at most [`MAX_TC_PER_TICK`] are
//! taken a base tick, and a TCP client that sends an impossible length is disconnected.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::Duration;

use fsw::cmd::decode_args;
use fsw::params::Params;
use fsw::protocol::frames::tc;
use fsw::pus::{TC_MIN_LEN, UPLINK_MAX_LEN, service};

/// Where the ground system's telemetry goes by default (Yamcs's usual TM port).
pub const DEFAULT_TM: &str = "127.0.0.1:10015";
/// Where telecommands are received by default (Yamcs's usual TC port).
pub const DEFAULT_TC: &str = "127.0.0.1:10025";
/// Telecommands taken from the endpoint in one base tick at most; the rest wait.
pub const MAX_TC_PER_TICK: usize = 8;
/// Sequence count the in-process ground station starts at when an outside ground shares the
/// link: the counts below are left to the outside one (its own start at 0), so that `/commands`,
/// which follows verifications by count, tells them apart (the flight software's repeat check
/// counts each source apart).
pub const INPROC_SEQ_START: u16 = 8192;

/// How the endpoint talks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// One packet a datagram.
    Udp,
    /// Packets back to back on a TCP connection, one for each direction.
    Tcp,
}

/// A parsed `--ground` value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GroundEndpoint {
    /// UDP or TCP.
    pub transport: Transport,
    /// Telemetry: sent to (UDP) or served on (TCP).
    pub tm: SocketAddr,
    /// Telecommands: received on (UDP) or served on (TCP).
    pub tc: SocketAddr,
}

impl GroundEndpoint {
    /// Parses `udp`, `udp:TM,TC`, `tcp` or `tcp:TM,TC`. An address that is not loopback is
    /// refused unless `remote` allows it.
    pub fn parse(text: &str, remote: bool) -> Result<GroundEndpoint, String> {
        let bad = |why: String| {
            format!(
                "--ground {text}: {why} (give udp, tcp, udp:TM_ADDR,TC_ADDR or tcp:TM_ADDR,TC_ADDR, e.g. udp:{DEFAULT_TM},{DEFAULT_TC})"
            )
        };
        let (kind, addrs) = match text.split_once(':') {
            Some((k, rest)) => (k, Some(rest)),
            None => (text, None),
        };
        // The endpoint carries bare packets: `-insecure` says so, the short names stay.
        let transport = match kind {
            "udp" | "udp-insecure" => Transport::Udp,
            "tcp" | "tcp-insecure" => Transport::Tcp,
            other => return Err(bad(format!("unknown transport `{other}`"))),
        };
        let (tm, tc) = match addrs {
            None => (DEFAULT_TM, DEFAULT_TC),
            Some(a) => a
                .split_once(',')
                .ok_or_else(|| bad("two addresses, telemetry then telecommands".into()))?,
        };
        let resolve = |what: &str, a: &str| -> Result<SocketAddr, String> {
            let addr = a
                .to_socket_addrs()
                .map_err(|e| bad(format!("{what} address `{a}`: {e}")))?
                .next()
                .ok_or_else(|| bad(format!("{what} address `{a}` has no address")))?;
            if !remote && !addr.ip().is_loopback() {
                return Err(bad(format!(
                    "{what} address {addr} is not loopback; add --ground-remote to use another network"
                )));
            }
            Ok(addr)
        };
        Ok(GroundEndpoint {
            transport,
            tm: resolve("telemetry", tm)?,
            tc: resolve("telecommand", tc)?,
        })
    }
}

impl core::fmt::Display for GroundEndpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.transport {
            Transport::Udp => write!(
                f,
                "udp: telemetry to {}, telecommands on {}",
                self.tm, self.tc
            ),
            Transport::Tcp => write!(
                f,
                "tcp: telemetry served on {}, telecommands on {}",
                self.tm, self.tc
            ),
        }
    }
}

/// What the endpoint did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RadioStats {
    /// Telemetry packets handed to the ground system.
    pub tm_sent: u64,
    /// Telemetry packets that could not be handed over (nobody listening, a closed client).
    pub tm_unsent: u64,
    /// Telecommands taken onto the uplink.
    pub tc_received: u64,
    /// Datagrams or framed packets dropped: too short, too long, or a broken frame.
    pub tc_dropped: u64,
}

enum Sockets {
    Udp {
        tm: UdpSocket,
        tc: UdpSocket,
    },
    Tcp {
        tm_listener: TcpListener,
        tc_listener: TcpListener,
        tm: Option<TcpStream>,
        tc: Option<TcpStream>,
        /// Bytes of a telecommand not yet whole.
        pending: Vec<u8>,
    },
}

/// The open endpoint.
pub struct Radio {
    endpoint: GroundEndpoint,
    sockets: Sockets,
    stats: RadioStats,
    /// Whether it carries transfer frames (the space link's) instead of bare packets.
    framed: bool,
}

/// Shortest TC frame taken from the endpoint: a control command in the clear (octets).
pub const TC_FRAME_MIN: usize = tc::PRIMARY_LEN + 1 + tc::FECF_LEN;
/// The receive buffer: the longest TC frame or packet, and one octet to see a longer one.
const RX_LEN: usize = 1 + if tc::FRAME_MAX > UPLINK_MAX_LEN {
    tc::FRAME_MAX
} else {
    UPLINK_MAX_LEN
};

fn io_err(what: String) -> impl FnOnce(std::io::Error) -> String {
    move |e| format!("{what}: {e}")
}

impl Radio {
    /// Opens the endpoint: binds the telecommand socket (and for TCP the telemetry listener).
    pub fn open(endpoint: GroundEndpoint) -> Result<Radio, String> {
        let sockets = match endpoint.transport {
            Transport::Udp => {
                let local = if endpoint.tm.is_ipv4() {
                    "127.0.0.1:0"
                } else {
                    "[::1]:0"
                };
                let local = if endpoint.tm.ip().is_loopback() {
                    local
                } else if endpoint.tm.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                };
                let tm = UdpSocket::bind(local)
                    .map_err(io_err("cannot open the telemetry socket".into()))?;
                let tc = UdpSocket::bind(endpoint.tc).map_err(io_err(format!(
                    "cannot receive telecommands on {}",
                    endpoint.tc
                )))?;
                tc.set_nonblocking(true).map_err(io_err(
                    "cannot set the telecommand socket non-blocking".into(),
                ))?;
                Sockets::Udp { tm, tc }
            }
            Transport::Tcp => {
                let listen = |a: SocketAddr, what: &str| -> Result<TcpListener, String> {
                    let l = TcpListener::bind(a)
                        .map_err(io_err(format!("cannot serve {what} on {a}")))?;
                    l.set_nonblocking(true).map_err(io_err(format!(
                        "cannot set the {what} listener non-blocking"
                    )))?;
                    Ok(l)
                };
                Sockets::Tcp {
                    tm_listener: listen(endpoint.tm, "telemetry")?,
                    tc_listener: listen(endpoint.tc, "telecommands")?,
                    tm: None,
                    tc: None,
                    pending: Vec::new(),
                }
            }
        };
        Ok(Radio {
            endpoint,
            sockets,
            stats: RadioStats::default(),
            framed: false,
        })
    }

    /// Opens a UDP endpoint that carries the space link's frames: each TM frame the ground
    /// receives is one datagram to `TM_ADDR`, each datagram on `TC_ADDR` one TC frame (8 to
    /// [`tc::FRAME_MAX`] octets; others are dropped and counted), as Yamcs's `UdpTmFrameLink`
    /// and `UdpTcFrameLink` send and receive them. Yamcs 5.13.2 has no TCP frame link, so
    /// neither has this.
    pub fn open_framed(endpoint: GroundEndpoint) -> Result<Radio, String> {
        if endpoint.transport != Transport::Udp {
            return Err(
                "transfer frames go by UDP (udp[:TM_ADDR,TC_ADDR]), as Yamcs's frame links do"
                    .into(),
            );
        }
        let mut r = Radio::open(endpoint)?;
        r.framed = true;
        Ok(r)
    }

    /// Whether it carries transfer frames.
    pub fn is_framed(&self) -> bool {
        self.framed
    }

    /// The endpoint as opened (port 0 replaced by the one the system chose).
    pub fn endpoint(&self) -> GroundEndpoint {
        let mut e = self.endpoint;
        match &self.sockets {
            Sockets::Udp { tc, .. } => {
                if let Ok(a) = tc.local_addr() {
                    e.tc = a;
                }
            }
            Sockets::Tcp {
                tm_listener,
                tc_listener,
                ..
            } => {
                if let Ok(a) = tm_listener.local_addr() {
                    e.tm = a;
                }
                if let Ok(a) = tc_listener.local_addr() {
                    e.tc = a;
                }
            }
        }
        e
    }

    /// What it did so far.
    pub fn stats(&self) -> RadioStats {
        self.stats
    }

    /// Hands a telemetry packet to the ground system; never blocks the loop for long (a TCP
    /// client that does not read within 50 ms is dropped).
    pub fn send_tm(&mut self, packet: &[u8]) {
        let ok = match &mut self.sockets {
            Sockets::Udp { tm, .. } => tm.send_to(packet, self.endpoint.tm).is_ok(),
            Sockets::Tcp {
                tm_listener, tm, ..
            } => {
                accept(tm_listener, tm, false);
                match tm {
                    Some(s) => {
                        if s.write_all(packet).is_ok() {
                            true
                        } else {
                            *tm = None;
                            false
                        }
                    }
                    None => false,
                }
            }
        };
        if ok {
            self.stats.tm_sent += 1;
        } else {
            self.stats.tm_unsent += 1;
        }
    }

    /// Telecommands received since the last call, at most [`MAX_TC_PER_TICK`].
    pub fn poll_tc(&mut self, out: &mut Vec<Vec<u8>>) {
        let mut buf = [0u8; RX_LEN];
        let sizes = if self.framed {
            TC_FRAME_MIN..=tc::FRAME_MAX
        } else {
            TC_MIN_LEN..=UPLINK_MAX_LEN
        };
        match &mut self.sockets {
            Sockets::Udp { tc, .. } => {
                while out.len() < MAX_TC_PER_TICK {
                    match tc.recv_from(&mut buf) {
                        Ok((n, _)) if sizes.contains(&n) => {
                            self.stats.tc_received += 1;
                            out.push(buf[..n].to_vec());
                        }
                        Ok(_) => self.stats.tc_dropped += 1,
                        Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                        // An ICMP port-unreachable from an earlier send, or the like: not ours.
                        Err(_) => break,
                    }
                }
            }
            Sockets::Tcp {
                tc_listener,
                tc,
                pending,
                ..
            } => {
                if tc.is_none() {
                    accept(tc_listener, tc, true);
                    pending.clear();
                }
                let Some(s) = tc else {
                    return;
                };
                let mut closed = false;
                loop {
                    match s.read(&mut buf) {
                        Ok(0) => {
                            closed = true;
                            break;
                        }
                        Ok(n) => {
                            pending.extend_from_slice(&buf[..n]);
                            if pending.len() > 16 * UPLINK_MAX_LEN {
                                break;
                            }
                        }
                        Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                        Err(_) => {
                            closed = true;
                            break;
                        }
                    }
                }
                // Whole packets, by their declared length.
                while out.len() < MAX_TC_PER_TICK && pending.len() >= 6 {
                    let n = usize::from(u16::from_be_bytes([pending[4], pending[5]])) + 7;
                    if !(TC_MIN_LEN..=UPLINK_MAX_LEN).contains(&n) {
                        // No way to find the next packet's start: the client goes.
                        self.stats.tc_dropped += 1;
                        pending.clear();
                        closed = true;
                        break;
                    }
                    if pending.len() < n {
                        break;
                    }
                    out.push(pending.drain(..n).collect());
                    self.stats.tc_received += 1;
                }
                if closed {
                    *tc = None;
                }
            }
        }
    }
}

/// Takes a waiting client onto `slot` if it is empty: a telemetry client is written with a
/// 50 ms timeout, a telecommand client read without blocking.
fn accept(listener: &TcpListener, slot: &mut Option<TcpStream>, reads: bool) {
    if slot.is_some() {
        return;
    }
    if let Ok((s, _)) = listener.accept() {
        let _ = s.set_nodelay(true);
        let set = if reads {
            s.set_nonblocking(true)
        } else {
            s.set_nonblocking(false)
                .and_then(|()| s.set_write_timeout(Some(Duration::from_millis(50))))
        };
        if set.is_ok() {
            *slot = Some(s);
        }
    }
}

/// `tm.bin` and `tc.bin` in a directory: every packet the ground received and sent, back to
/// back, as a file link or any space packet decoder reads them.
pub struct PacketFiles {
    dir: PathBuf,
    tm: std::io::BufWriter<std::fs::File>,
    tc: std::io::BufWriter<std::fs::File>,
    error: Option<String>,
}

impl PacketFiles {
    /// Creates `dir` if needed and the two files in it (replacing earlier ones).
    pub fn create(dir: &Path) -> Result<PacketFiles, String> {
        std::fs::create_dir_all(dir).map_err(|e| {
            format!(
                "--packets {}: cannot create the directory: {e}",
                dir.display()
            )
        })?;
        let open = |name: &str| {
            let p = dir.join(name);
            std::fs::File::create(&p)
                .map(std::io::BufWriter::new)
                .map_err(|e| format!("--packets {}: cannot write: {e}", p.display()))
        };
        Ok(PacketFiles {
            dir: dir.to_path_buf(),
            tm: open("tm.bin")?,
            tc: open("tc.bin")?,
            error: None,
        })
    }

    fn write(&mut self, tm: bool, packet: &[u8]) {
        let (f, name) = if tm {
            (&mut self.tm, "tm.bin")
        } else {
            (&mut self.tc, "tc.bin")
        };
        if let Err(e) = f.write_all(packet)
            && self.error.is_none()
        {
            self.error = Some(format!("{}: {e}", self.dir.join(name).display()));
        }
    }

    /// A telemetry packet as the ground received it.
    pub fn tm(&mut self, packet: &[u8]) {
        self.write(true, packet);
    }

    /// A telecommand as the ground sent it.
    pub fn tc(&mut self, packet: &[u8]) {
        self.write(false, packet);
    }

    /// Flushes both files; the first write error, if any.
    pub fn finish(mut self) -> Result<(), String> {
        for (f, name) in [(&mut self.tm, "tm.bin"), (&mut self.tc, "tc.bin")] {
            if let Err(e) = f.flush()
                && self.error.is_none()
            {
                self.error = Some(format!("{}: {e}", self.dir.join(name).display()));
            }
        }
        match self.error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// A telecommand from outside described with the dictionary: its name and argument text, or
/// its message type when it is none of the dictionary's commands.
pub fn describe_tc(packet: &[u8]) -> (&'static str, String) {
    let n = packet.len();
    if n < TC_MIN_LEN {
        return ("unknown", format!("{n} bytes"));
    }
    let (svc, st) = (packet[7], packet[8]);
    let data = &packet[11..n - 2];
    let params = Params::default();
    let decoded = if svc == service::FUNCTION && st == 1 {
        data.split_first()
            .and_then(|(op, args)| decode_args(*op, args, &params).ok())
    } else {
        fsw::cmd::SPECS
            .iter()
            .find(|c| {
                let t = fsw::pus::tc_type(c.opcode);
                !fsw::pus::is_function(c.opcode) && t.type_id == svc && t.subtype_id == st
            })
            .and_then(|c| decode_args(c.opcode as u8, data, &params).ok())
    };
    match decoded {
        Some(c) => (c.name(), c.args_text().to_string()),
        None => match (svc, st) {
            (service::SCHEDULING, 1) => ("schedule_enable", String::new()),
            (service::SCHEDULING, 2) => ("schedule_disable", String::new()),
            (service::SCHEDULING, 3) => ("schedule_reset", String::new()),
            (service::SCHEDULING, 4) => (
                "schedule_insert",
                // After the sub-schedule ID: N.
                format!("activities={}", data.get(1).copied().unwrap_or(0)),
            ),
            (service::SCHEDULING, 5) => ("schedule_delete", String::new()),
            _ => (
                "unknown",
                format!("tc({svc},{st}), {} bytes of data", data.len()),
            ),
        },
    }
}

/// The telecommands a TC(11,4) from outside carries (sub-schedule ID, N, then per activity
/// its release time with its P-field and its packet), in order; none for any other packet.
/// What is untrusted is read only as far as it parses: a cut or malformed activity ends the
/// list (the flight software refuses such an insert whole).
pub fn activities(packet: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let n = packet.len();
    if n < TC_MIN_LEN || (packet[7], packet[8]) != (service::SCHEDULING, 4) {
        return out;
    }
    let data = &packet[11..n - 2];
    let Some(&count) = data.get(1) else {
        return out;
    };
    let mut at = 2;
    for _ in 0..count {
        let Some(Ok((_, time_len))) = data.get(at..).and_then(fsw::pus::read_cuc_pfield) else {
            break;
        };
        at += time_len;
        let Some(len) = data
            .get(at + 4..at + 6)
            .map(|l| usize::from(u16::from_be_bytes([l[0], l[1]])) + 7)
        else {
            break;
        };
        let Some(tc) = data.get(at..at + len) else {
            break;
        };
        out.push(tc);
        at += len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsw::cmd::Command;
    use fsw::modes::Mode;

    #[test]
    fn endpoints_parse_with_loopback_defaults() {
        let e = GroundEndpoint::parse("udp", false).unwrap();
        assert_eq!(e.transport, Transport::Udp);
        assert_eq!(e.tm.to_string(), DEFAULT_TM);
        assert_eq!(e.tc.to_string(), DEFAULT_TC);
        let e = GroundEndpoint::parse("udp-insecure", false).unwrap();
        assert_eq!(
            (e.transport, e.tm.to_string()),
            (Transport::Udp, DEFAULT_TM.into())
        );
        let e = GroundEndpoint::parse("tcp-insecure:127.0.0.1:1,127.0.0.1:2", false).unwrap();
        assert_eq!((e.transport, e.tc.port()), (Transport::Tcp, 2));
        let e = GroundEndpoint::parse("tcp:127.0.0.1:1,127.0.0.1:2", false).unwrap();
        assert_eq!(
            (e.transport, e.tm.port(), e.tc.port()),
            (Transport::Tcp, 1, 2)
        );
        for bad in [
            "udpx",
            "udp-secure",
            "udp:127.0.0.1:1",
            "tcp:nowhere,127.0.0.1:2",
            "serial:1,2",
        ] {
            assert!(GroundEndpoint::parse(bad, false).is_err(), "{bad}");
        }
        let remote = GroundEndpoint::parse("udp:192.0.2.1:1,127.0.0.1:2", false).unwrap_err();
        assert!(remote.contains("not loopback"), "{remote}");
        assert!(GroundEndpoint::parse("udp:192.0.2.1:1,127.0.0.1:2", true).is_ok());
    }

    #[test]
    fn udp_carries_packets_both_ways_and_drops_bad_datagrams() {
        let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
        ground
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let spec = format!("udp:{},127.0.0.1:0", ground.local_addr().unwrap());
        let mut radio = Radio::open(GroundEndpoint::parse(&spec, false).unwrap()).unwrap();
        radio.send_tm(&[1, 2, 3]);
        let mut buf = [0u8; 16];
        let (n, _) = ground.recv_from(&mut buf).unwrap();
        assert_eq!(&buf[..n], &[1, 2, 3]);

        let tc_addr = radio.endpoint().tc;
        let good = fsw::pus::encode_tc(3, &Command::SetMode { mode: Mode::Idle });
        ground.send_to(&[0u8; 4], tc_addr).unwrap();
        ground.send_to(&good, tc_addr).unwrap();
        ground.send_to(&[0u8; UPLINK_MAX_LEN + 1], tc_addr).unwrap();
        let mut got = Vec::new();
        for _ in 0..200 {
            radio.poll_tc(&mut got);
            if radio.stats().tc_dropped == 2 && !got.is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(got, vec![good.to_vec()]);
        assert_eq!(radio.stats().tc_dropped, 2);
        assert_eq!(describe_tc(&got[0]).0, "set_mode");
    }

    #[test]
    fn a_framed_endpoint_takes_tc_frames_by_their_bounds_and_only_over_udp() {
        let tcp = GroundEndpoint::parse("tcp:127.0.0.1:0,127.0.0.1:0", false).unwrap();
        let e = Radio::open_framed(tcp).err().unwrap();
        assert!(e.contains("UDP"), "{e}");
        let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
        let spec = format!("udp:{},127.0.0.1:0", ground.local_addr().unwrap());
        let mut radio = Radio::open_framed(GroundEndpoint::parse(&spec, false).unwrap()).unwrap();
        assert!(radio.is_framed());
        let tc_addr = radio.endpoint().tc;
        // A clear Unlock (8 octets) and the longest secured frame are taken; one octet less,
        // or one more, is dropped. A packet-sized datagram is a frame's size too: taken.
        let mut unlock = [0u8; tc::CLEAR_CONTROL_MAX];
        let n = tc::write_clear_control(tc::ControlCommand::Unlock, &mut unlock).unwrap();
        ground.send_to(&unlock[..n - 1], tc_addr).unwrap();
        ground.send_to(&unlock[..n], tc_addr).unwrap();
        ground.send_to(&[7u8; tc::FRAME_MAX], tc_addr).unwrap();
        ground.send_to(&[7u8; tc::FRAME_MAX + 1], tc_addr).unwrap();
        let mut got = Vec::new();
        for _ in 0..200 {
            radio.poll_tc(&mut got);
            if radio.stats().tc_dropped == 2 && got.len() == 2 {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(got, vec![unlock[..n].to_vec(), vec![7u8; tc::FRAME_MAX]]);
        assert_eq!(radio.stats().tc_dropped, 2);
    }

    #[test]
    fn tcp_frames_packets_by_their_length() {
        let spec = "tcp:127.0.0.1:0,127.0.0.1:0";
        let mut radio = Radio::open(GroundEndpoint::parse(spec, false).unwrap()).unwrap();
        let e = radio.endpoint();
        let mut tm = TcpStream::connect(e.tm).unwrap();
        let mut tc = TcpStream::connect(e.tc).unwrap();
        let a = fsw::pus::encode_tc(1, &Command::NoOp {});
        let b = fsw::pus::encode_tc(2, &Command::SetMode { mode: Mode::Safe });
        let mut both = a.to_vec();
        both.extend_from_slice(&b);
        // Split mid-packet: the second arrives whole only with its tail.
        tc.write_all(&both[..both.len() - 3]).unwrap();
        let mut got = Vec::new();
        for _ in 0..200 {
            radio.poll_tc(&mut got);
            if !got.is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(got, vec![a.to_vec()]);
        tc.write_all(&both[both.len() - 3..]).unwrap();
        for _ in 0..200 {
            radio.poll_tc(&mut got);
            if got.len() == 2 {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(got, vec![a.to_vec(), b.to_vec()]);
        // Telemetry once the client is there.
        for _ in 0..200 {
            radio.send_tm(&[9, 8, 7]);
            if radio.stats().tm_sent > 0 {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut three = [0u8; 3];
        tm.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        tm.read_exact(&mut three).unwrap();
        assert_eq!(three, [9, 8, 7]);
    }

    #[test]
    fn a_schedule_insert_from_outside_gives_its_telecommands() {
        use fsw::pus::{TimeOrigin, encode_insert};
        use fsw::time::Instant;
        let a = fsw::pus::encode_tc(7, &Command::NoOp {});
        let b = fsw::pus::encode_tc(8, &Command::SetMode { mode: Mode::Idle });
        let at = Instant::from_nanos(3_000_000_000);
        let insert = encode_insert(9, TimeOrigin(0), &[(at, &a[..]), (at, &b[..])]).unwrap();
        assert_eq!(activities(&insert), vec![&a[..], &b[..]]);
        assert_eq!(describe_tc(&insert).1, "activities=2");
        // Any other telecommand carries none; a cut insert gives what is whole (its CRC no
        // longer matters here: the flight software refuses it).
        assert!(activities(&a).is_empty());
        let cut = &insert[..insert.len() - b.len()];
        assert_eq!(activities(cut), vec![&a[..]]);
        assert!(activities(&insert[..TC_MIN_LEN - 1]).is_empty());
    }
}
