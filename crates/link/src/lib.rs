//! The link between the plant's side and a flight computer process: the transports that carry
//! [`fsw::node`]'s messages (a UDP or Unix datagram socket, a byte stream each way), the
//! addresses they are opened at, and why one failed. The flight computer's process
//! (`fsw-node`) is built from this crate and `fsw` alone: none of the simulator's crates.

use std::io::{Read, Write};
use std::net::{SocketAddr, UdpSocket};
#[cfg(unix)]
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration as WallDuration;

use fsw::node::{
    BootError, HEADER_LEN, KEY_LEN, LinkKey, MAX_MESSAGE, MessageError, TRAILER_LEN, Transport,
    declared_length,
};

/// How long the plant side waits for the flight computer to start (its ready message): long
/// enough for a loaded 2-core machine booting the emulated board.
pub const ANSWER_TIMEOUT: WallDuration = WallDuration::from_secs(20);

/// The plant side's watchdog: in a run, the link is declared lost when no valid answer has
/// come for this long (lockstep and real time alike), and the run ends within a second of the
/// flight computer's last answer. A tick's answer takes 20–60 µs over a socket and under 1 ms
/// on the emulated board; this leaves a loaded machine's scheduling hiccups room.
pub const LINK_WATCHDOG: WallDuration = WallDuration::from_millis(500);

/// Why the link to the flight computer failed.
#[derive(Debug)]
pub enum LinkError {
    /// A socket, pipe or process call failed (what was being done, the error).
    Io(String, std::io::Error),
    /// The flight computer sent something unreadable or unexpected.
    Message(MessageError),
    /// It did not answer in time.
    Timeout(&'static str),
    /// It refused the configuration.
    Boot(BootError),
    /// The flight computer could not be started or found (why).
    Start(String),
    /// An actuator frame that is not the answer to the tick just sent (why).
    Stale(String),
    /// No valid answer within the watchdog's bound (how long it waited, messages dropped in
    /// that time).
    Lost(WallDuration, u64),
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Io(what, e) => write!(f, "{what}: {e}"),
            LinkError::Message(e) => write!(f, "the flight computer's message was refused: {e}"),
            LinkError::Timeout(what) => write!(
                f,
                "the flight computer did not answer {what} within {} s",
                ANSWER_TIMEOUT.as_secs()
            ),
            LinkError::Boot(e) => write!(f, "{e}"),
            LinkError::Start(why) => write!(f, "{why}"),
            LinkError::Stale(why) => write!(f, "{why}"),
            LinkError::Lost(waited, dropped) => {
                write!(
                    f,
                    "the link to the flight computer is lost: no valid answer for {:.3} s \
                     (watchdog); the actuators were put safe (valves shut, motors zero)",
                    waited.as_secs_f64()
                )?;
                if *dropped > 0 {
                    write!(f, "; {dropped} messages dropped in that time")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for LinkError {}

/// The [`LinkError`] of an I/O call doing `what`: a receive that timed out is a [`LinkError::Timeout`].
pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LinkError {
    let what = what.into();
    move |e| {
        if matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
        ) {
            LinkError::Timeout("a message")
        } else {
            LinkError::Io(what, e)
        }
    }
}

/// An address a flight computer listens on: `udp:HOST:PORT` or `unix:PATH`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// A UDP socket.
    Udp(SocketAddr),
    /// A Unix datagram socket at a path.
    Unix(PathBuf),
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(a) = s.strip_prefix("udp:") {
            return a
                .parse()
                .map(Endpoint::Udp)
                .map_err(|e| format!("{s}: not a HOST:PORT address ({e})"));
        }
        if let Some(p) = s.strip_prefix("unix:") {
            if p.is_empty() {
                return Err(format!("{s}: the socket path is empty"));
            }
            return Ok(Endpoint::Unix(PathBuf::from(p)));
        }
        Err(format!(
            "{s}: expected udp:HOST:PORT or unix:PATH (e.g. udp:127.0.0.1:4000)"
        ))
    }
}

impl core::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Endpoint::Udp(a) => write!(f, "udp:{a}"),
            Endpoint::Unix(p) => write!(f, "unix:{}", p.display()),
        }
    }
}

/// A datagram socket, one message per datagram. The flight side answers whoever wrote last.
pub enum Datagram {
    /// UDP.
    Udp(UdpSocket),
    /// Unix datagram; the path this end is bound to, removed on drop.
    #[cfg(unix)]
    Unix(UnixDatagram, Option<PathBuf>),
}

impl Datagram {
    /// The flight computer's end: bound to `at`, answering whoever writes.
    pub fn listen(at: &Endpoint) -> Result<Datagram, LinkError> {
        match at {
            Endpoint::Udp(a) => UdpSocket::bind(a)
                .map(Datagram::Udp)
                .map_err(io(format!("cannot listen on udp:{a}"))),
            #[cfg(unix)]
            Endpoint::Unix(p) => {
                remove_stale_socket(p)?;
                UnixDatagram::bind(p)
                    .map(|s| Datagram::Unix(s, Some(p.clone())))
                    .map_err(io(format!("cannot listen on unix:{}", p.display())))
            }
            #[cfg(not(unix))]
            Endpoint::Unix(_) => Err(LinkError::Start(
                "Unix datagram sockets need a Unix system".into(),
            )),
        }
    }

    /// The plant's end, connected to the flight computer at `to`; a Unix socket binds its own
    /// path beside `to`'s (a datagram's answer needs an address to go to).
    pub fn connect(to: &Endpoint) -> Result<Datagram, LinkError> {
        let d = match to {
            Endpoint::Udp(a) => {
                // Loopback to loopback: nothing else on the machine's networks reaches this end.
                let local: SocketAddr = match (a.is_ipv4(), a.ip().is_loopback()) {
                    (true, true) => "127.0.0.1:0",
                    (true, false) => "0.0.0.0:0",
                    (false, true) => "[::1]:0",
                    (false, false) => "[::]:0",
                }
                .parse()
                .map_err(|e| LinkError::Start(format!("{e}")))?;
                let s = UdpSocket::bind(local).map_err(io("cannot open a UDP socket"))?;
                s.connect(a).map_err(io(format!("cannot reach udp:{a}")))?;
                Datagram::Udp(s)
            }
            #[cfg(unix)]
            Endpoint::Unix(p) => {
                let mine = p.with_extension(format!("plant-{}", std::process::id()));
                remove_stale_socket(&mine)?;
                let s = UnixDatagram::bind(&mine)
                    .map_err(io(format!("cannot bind unix:{}", mine.display())))?;
                s.connect(p)
                    .map_err(io(format!("cannot reach unix:{}", p.display())))?;
                Datagram::Unix(s, Some(mine))
            }
            #[cfg(not(unix))]
            Endpoint::Unix(_) => {
                return Err(LinkError::Start(
                    "Unix datagram sockets need a Unix system".into(),
                ));
            }
        };
        d.set_timeout(Some(ANSWER_TIMEOUT))?;
        Ok(d)
    }

    /// Where this end listens.
    pub fn local(&self) -> Result<Endpoint, LinkError> {
        match self {
            Datagram::Udp(s) => s
                .local_addr()
                .map(Endpoint::Udp)
                .map_err(io("cannot read the socket's address")),
            #[cfg(unix)]
            Datagram::Unix(_, p) => p
                .clone()
                .map(Endpoint::Unix)
                .ok_or_else(|| LinkError::Start("an unbound Unix socket".into())),
        }
    }

    /// How long a receive waits (`None`: for ever).
    pub fn set_timeout(&self, t: Option<WallDuration>) -> Result<(), LinkError> {
        match self {
            Datagram::Udp(s) => s.set_read_timeout(t),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.set_read_timeout(t),
        }
        .map_err(io("cannot set the socket's timeout"))
    }
}

/// Removes a socket left at `p` by an earlier run; anything else there is left alone and
/// refused.
#[cfg(unix)]
fn remove_stale_socket(p: &Path) -> Result<(), LinkError> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::symlink_metadata(p) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(LinkError::Io(format!("cannot look at {}", p.display()), e)),
        Ok(m) if m.file_type().is_socket() => std::fs::remove_file(p)
            .map_err(|e| LinkError::Io(format!("cannot remove the old socket {}", p.display()), e)),
        Ok(_) => Err(LinkError::Start(format!(
            "cannot listen on unix:{}: a file that is not a socket is there (it is left as it \
             is; give another path)",
            p.display()
        ))),
    }
}

impl Drop for Datagram {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Datagram::Unix(_, Some(p)) = self {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The flight computer's side of a [`Datagram`]: each datagram with the address it came from,
/// each answer to an address. The caller keeps to one peer (`fsw-node` serves one run at a time).
pub struct Listening {
    socket: Datagram,
}

/// The address a datagram came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Peer {
    /// A UDP address.
    Udp(SocketAddr),
    /// A Unix socket's path; `None` for an unbound socket (which cannot be answered).
    #[cfg(unix)]
    Unix(Option<PathBuf>),
}

impl core::fmt::Display for Peer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Peer::Udp(a) => write!(f, "udp:{a}"),
            #[cfg(unix)]
            Peer::Unix(Some(p)) => write!(f, "unix:{}", p.display()),
            #[cfg(unix)]
            Peer::Unix(None) => write!(f, "an unbound Unix socket"),
        }
    }
}

impl Listening {
    /// Listens on `at`.
    pub fn new(at: &Endpoint) -> Result<Self, LinkError> {
        Ok(Self {
            socket: Datagram::listen(at)?,
        })
    }

    /// Where it listens (the port a `:0` address was given).
    pub fn local(&self) -> Result<Endpoint, LinkError> {
        self.socket.local()
    }

    /// How long a receive waits.
    pub fn set_timeout(&self, t: Option<WallDuration>) -> Result<(), LinkError> {
        self.socket.set_timeout(t)
    }

    /// The next datagram into `buf` (at most its length: a longer one is cut, and refused by
    /// its length check), and who sent it.
    pub fn recv_from(&mut self, buf: &mut [u8]) -> Result<(usize, Peer), LinkError> {
        match &self.socket {
            Datagram::Udp(s) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                Ok((n, Peer::Udp(from)))
            }
            #[cfg(unix)]
            Datagram::Unix(s, _) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                Ok((n, Peer::Unix(from.as_pathname().map(Path::to_path_buf))))
            }
        }
    }

    /// Sends `msg` to `to`.
    pub fn send_to(&self, msg: &[u8], to: &Peer) -> Result<(), LinkError> {
        match (&self.socket, to) {
            (Datagram::Udp(s), Peer::Udp(to)) => s.send_to(msg, to).map(|_| ()).map_err(io("send")),
            #[cfg(unix)]
            (Datagram::Unix(s, _), Peer::Unix(Some(to))) => {
                s.send_to(msg, to).map(|_| ()).map_err(io("send"))
            }
            _ => Err(LinkError::Start(format!(
                "cannot answer {to}: not an address of this socket's kind"
            ))),
        }
    }
}

impl Transport for Datagram {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match self {
            Datagram::Udp(s) => s.recv(buf),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.recv(buf),
        }
        .map_err(io("receive from the flight computer"))
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        match self {
            Datagram::Udp(s) => s.send(msg),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.send(msg),
        }
        .map(|_| ())
        .map_err(io("send to the flight computer"))
    }
}

/// A byte stream each way (a pair of FIFOs to the emulated board), each message framed by the
/// length in its header. A thread reads the flight side's stream, so that a receive can be given
/// a timeout (a FIFO's read has none): the watchdog's.
pub struct Stream<W: Write> {
    rx: mpsc::Receiver<Result<Vec<u8>, LinkError>>,
    /// Where the plant side's messages go.
    tx: W,
    timeout: Option<WallDuration>,
}

impl<W: Write> Stream<W> {
    /// Reads messages from `rx` in a thread of its own (it ends when `rx` ends or fails, or
    /// gives a length that is not a message's), writes them to `tx`.
    pub fn new<R: Read + Send + 'static>(mut rx: R, tx: W) -> Self {
        let (to, from) = mpsc::sync_channel(4);
        std::thread::spawn(move || {
            loop {
                let m = read_message(&mut rx);
                let end = m.is_err();
                if to.send(m).is_err() || end {
                    return;
                }
            }
        });
        Self {
            rx: from,
            tx,
            timeout: Some(ANSWER_TIMEOUT),
        }
    }
}

/// One message from a byte stream, framed by its header's length.
fn read_message(rx: &mut impl Read) -> Result<Vec<u8>, LinkError> {
    let mut header = [0u8; HEADER_LEN];
    rx.read_exact(&mut header)
        .map_err(io("read from the flight computer"))?;
    let n = declared_length(&header);
    if !(HEADER_LEN + TRAILER_LEN..=MAX_MESSAGE).contains(&n) {
        return Err(LinkError::Message(MessageError::Length {
            declared: n,
            got: HEADER_LEN,
        }));
    }
    let mut m = vec![0u8; n];
    m[..HEADER_LEN].copy_from_slice(&header);
    rx.read_exact(&mut m[HEADER_LEN..])
        .map_err(io("read from the flight computer"))?;
    Ok(m)
}

impl<W: Write> Transport for Stream<W> {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let m = match self.timeout {
            Some(t) => self.rx.recv_timeout(t).map_err(|e| match e {
                mpsc::RecvTimeoutError::Timeout => LinkError::Timeout("a message"),
                mpsc::RecvTimeoutError::Disconnected => {
                    LinkError::Start("the flight computer's stream has ended".into())
                }
            })?,
            None => self
                .rx
                .recv()
                .map_err(|_| LinkError::Start("the flight computer's stream has ended".into()))?,
        }?;
        let room = buf.len();
        let to = buf
            .get_mut(..m.len())
            .ok_or(LinkError::Message(MessageError::Length {
                declared: m.len(),
                got: room,
            }))?;
        to.copy_from_slice(&m);
        Ok(m.len())
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        self.tx
            .write_all(msg)
            .and_then(|_| self.tx.flush())
            .map_err(io("write to the flight computer"))
    }
}

/// A transport whose receive can be given a timeout.
pub trait Timed {
    /// How long a receive waits (`None`: for ever).
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError>;

    /// Whether its far side can be paced by the wall clock (real time); the emulated board
    /// cannot: its time is its instruction count.
    fn paced(&self) -> bool {
        true
    }
}

impl Timed for Datagram {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        Datagram::set_timeout(self, t)
    }
}

impl<W: Write> Timed for Stream<W> {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        self.timeout = t;
        Ok(())
    }

    fn paced(&self) -> bool {
        false
    }
}

/// A fresh random link key's bytes, from the operating system.
pub fn fresh_key() -> Result<[u8; KEY_LEN], LinkError> {
    let mut k = [0u8; KEY_LEN];
    getrandom::fill(&mut k).map_err(|e| LinkError::Start(format!("no random key: {e}")))?;
    Ok(k)
}

/// A random number (a session proposal or nonce), from the operating system.
pub fn random_u64() -> Result<u64, LinkError> {
    let mut b = [0u8; 8];
    getrandom::fill(&mut b).map_err(|e| LinkError::Start(format!("no random number: {e}")))?;
    Ok(u64::from_le_bytes(b))
}

/// A key's text as a key file holds it: 64 hexadecimal digits and a newline.
pub fn key_text(k: &[u8; KEY_LEN]) -> String {
    let mut s: String = k.iter().map(|b| format!("{b:02x}")).collect();
    s.push('\n');
    s
}

/// Reads a key file (64 hexadecimal digits): refused, with the file and the reason, when it
/// cannot be read, is readable by its group or others (it must be mode 600 or stricter), or does
/// not hold a key.
pub fn read_key_file(path: &Path) -> Result<LinkKey, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: {e}"))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(format!(
                "{shown}: the key file is readable by others (mode {mode:03o}); make it the \
                 owner's alone: chmod 600 {shown}"
            ));
        }
    }
    if !meta.is_file() || meta.len() > 256 {
        return Err(format!(
            "{shown}: not a key file (64 hexadecimal digits and a newline)"
        ));
    }
    let text = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    LinkKey::from_hex(&text).map_err(|e| format!("{shown}: not a link key: {e}"))
}

/// Writes `k` to a new key file at `path`, mode 600 from its creation.
pub fn write_key_file(path: &Path, k: &[u8; KEY_LEN]) -> Result<(), LinkError> {
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    let mut f = o
        .open(path)
        .map_err(io(format!("cannot create the key file {}", path.display())))?;
    f.write_all(key_text(k).as_bytes())
        .map_err(io(format!("cannot write the key file {}", path.display())))
}

/// The line `fsw-node` prints once it listens: `fsw-node: listening on udp:127.0.0.1:4000`.
pub const LISTENING: &str = "fsw-node: listening on ";

#[cfg(test)]
mod tests {
    use super::*;

    /// A directory of this test's own, removed first.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("freeflyer-link-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_key_is_written_mode_600_as_64_digits_and_read_back() {
        let k: [u8; KEY_LEN] = core::array::from_fn(|i| (i * 29 + 3) as u8);
        let text = key_text(&k);
        assert_eq!(text.len(), 2 * KEY_LEN + 1);
        assert!(text.ends_with('\n'));
        assert_eq!(&text[..4], "0320");
        assert!(
            text[..2 * KEY_LEN]
                .bytes()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        );
        let d = scratch("key");
        let path = d.join("run.key");
        write_key_file(&path, &k).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
        }
        assert!(read_key_file(&path).is_ok());
        // A key file is never overwritten.
        assert!(matches!(write_key_file(&path, &k), Err(LinkError::Io(..))));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_key_file_is_refused_with_its_name_and_the_reason() {
        let d = scratch("bad-keys");
        let k = [7u8; KEY_LEN];
        let refused = |path: &Path| read_key_file(path).err().unwrap_or_default();
        let missing = d.join("missing.key");
        assert!(refused(&missing).starts_with(&missing.display().to_string()));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let open = d.join("open.key");
            write_key_file(&open, &k).unwrap();
            for mode in [0o640, 0o604, 0o610] {
                std::fs::set_permissions(&open, std::fs::Permissions::from_mode(mode)).unwrap();
                let e = refused(&open);
                assert!(
                    e.contains(&format!("mode {mode:03o}")) && e.contains("chmod 600"),
                    "{e}"
                );
            }
            std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o400)).unwrap();
            assert!(read_key_file(&open).is_ok(), "read-only to its owner");
            let dir = d.join("dir.key");
            std::fs::create_dir(&dir).unwrap();
            std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
            assert!(refused(&dir).contains("not a key file"));
        }
        // A file made mode 600 by `write_key_file`, then given `body`.
        let write600 = |name: &str, body: &[u8]| {
            let p = d.join(name);
            write_key_file(&p, &k).unwrap();
            std::fs::write(&p, body).unwrap();
            p
        };
        let just = write600(
            "256.key",
            &[&key_text(&k).into_bytes()[..], &[b' '; 256 - 65]].concat(),
        );
        assert!(read_key_file(&just).is_ok(), "256 octets, the most");
        let long = write600("257.key", &[b' '; 257]);
        assert!(refused(&long).contains("not a key file"));
        let junk = write600("junk.key", &[b'z'; 64]);
        assert!(refused(&junk).contains("not a link key"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn each_link_error_says_what_failed() {
        let e = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        let io_text = LinkError::Io("cannot open a UDP socket".into(), e).to_string();
        assert!(
            io_text.starts_with("cannot open a UDP socket: "),
            "{io_text}"
        );
        let m = LinkError::Message(MessageError::Auth).to_string();
        assert!(
            m.starts_with("the flight computer's message was refused: ")
                && m.ends_with(&MessageError::Auth.to_string()),
            "{m}"
        );
        assert_eq!(
            LinkError::Timeout("its ready message").to_string(),
            "the flight computer did not answer its ready message within 20 s"
        );
        assert_eq!(
            LinkError::Boot(BootError::Busy).to_string(),
            BootError::Busy.to_string()
        );
        assert_eq!(LinkError::Start("no QEMU".into()).to_string(), "no QEMU");
        assert_eq!(LinkError::Stale("tick 3".into()).to_string(), "tick 3");
        let quiet = LinkError::Lost(WallDuration::from_millis(512), 0).to_string();
        assert!(
            quiet.contains("no valid answer for 0.512 s (watchdog)")
                && quiet.ends_with("(valves shut, motors zero)"),
            "{quiet}"
        );
        let noisy = LinkError::Lost(WallDuration::from_millis(500), 7).to_string();
        assert!(
            noisy.starts_with("the link to the flight computer is lost")
                && noisy.ends_with("; 7 messages dropped in that time"),
            "{noisy}"
        );
    }

    #[test]
    fn a_receive_that_times_out_is_a_timeout_and_any_other_failure_names_the_call() {
        for kind in [std::io::ErrorKind::WouldBlock, std::io::ErrorKind::TimedOut] {
            let e = io("receive")(std::io::Error::from(kind));
            assert!(
                matches!(e, LinkError::Timeout("a message")),
                "{kind:?}: {e}"
            );
        }
        let e =
            io(String::from("send"))(std::io::Error::from(std::io::ErrorKind::ConnectionRefused));
        assert!(
            matches!(&e, LinkError::Io(what, _) if what == "send"),
            "{e}"
        );
    }

    #[test]
    fn an_endpoint_is_read_from_its_text_and_written_back_the_same() {
        for text in ["udp:127.0.0.1:4000", "udp:[::1]:9", "unix:/run/fsw.sock"] {
            let e: Endpoint = text.parse().unwrap();
            assert_eq!(e.to_string(), text);
        }
        assert_eq!(
            "unix:rel/path".parse::<Endpoint>(),
            Ok(Endpoint::Unix(PathBuf::from("rel/path")))
        );
        assert_eq!(
            "udp:127.0.0.1:4000".parse::<Endpoint>(),
            Ok(Endpoint::Udp(SocketAddr::from(([127, 0, 0, 1], 4000))))
        );
        let bad = "udp:localhost".parse::<Endpoint>().unwrap_err();
        assert!(
            bad.starts_with("udp:localhost: not a HOST:PORT address ("),
            "{bad}"
        );
        assert_eq!(
            "unix:".parse::<Endpoint>(),
            Err("unix:: the socket path is empty".into())
        );
        let other = "tcp:127.0.0.1:1".parse::<Endpoint>().unwrap_err();
        assert!(
            other.starts_with("tcp:127.0.0.1:1: expected udp:HOST:PORT or unix:PATH"),
            "{other}"
        );
    }

    #[test]
    fn a_peer_is_shown_as_an_endpoint_is() {
        let a = SocketAddr::from(([127, 0, 0, 1], 4001));
        assert_eq!(Peer::Udp(a).to_string(), "udp:127.0.0.1:4001");
        #[cfg(unix)]
        {
            assert_eq!(
                Peer::Unix(Some(PathBuf::from("/tmp/x"))).to_string(),
                "unix:/tmp/x"
            );
            assert_eq!(Peer::Unix(None).to_string(), "an unbound Unix socket");
        }
    }

    /// How long a receive on `d` waits, as its socket says.
    fn read_timeout(d: &Datagram) -> Option<WallDuration> {
        match d {
            Datagram::Udp(s) => s.read_timeout(),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.read_timeout(),
        }
        .unwrap()
    }

    /// Each end's messages reach the other over `to`, answered to whoever wrote; a receive with
    /// nothing sent ends at its timeout; an answer to a peer of the other kind is refused.
    fn round_trip(to: &Endpoint) -> (Peer, Endpoint) {
        let mut node = Listening::new(to).unwrap();
        // A lost message fails the test rather than hanging it.
        node.set_timeout(Some(WallDuration::from_secs(5))).unwrap();
        assert_eq!(read_timeout(&node.socket), Some(WallDuration::from_secs(5)));
        let at = node.local().unwrap();
        let mut plant = Datagram::connect(&at).unwrap();
        assert_eq!(read_timeout(&plant), Some(ANSWER_TIMEOUT));
        assert!(Timed::paced(&plant));
        plant.send(b"tick 1").unwrap();
        let mut buf = [0u8; 64];
        let (n, from) = node.recv_from(&mut buf).unwrap();
        assert_eq!(&buf[..n], b"tick 1");
        node.send_to(b"reply 1", &from).unwrap();
        assert_eq!(plant.recv(&mut buf).unwrap(), 7);
        assert_eq!(&buf[..7], b"reply 1");
        // A datagram longer than the buffer is cut to it.
        plant.send(&[9u8; 40]).unwrap();
        let mut small = [0u8; 16];
        assert_eq!(node.recv_from(&mut small).unwrap().0, 16);
        node.set_timeout(Some(WallDuration::from_millis(20)))
            .unwrap();
        assert!(matches!(
            node.recv_from(&mut buf),
            Err(LinkError::Timeout(_))
        ));
        Timed::set_timeout(&mut plant, Some(WallDuration::from_millis(20))).unwrap();
        assert_eq!(read_timeout(&plant), Some(WallDuration::from_millis(20)));
        assert!(matches!(plant.recv(&mut buf), Err(LinkError::Timeout(_))));
        let other = match from {
            Peer::Udp(_) => {
                #[cfg(unix)]
                {
                    Peer::Unix(Some(PathBuf::from("/nonexistent")))
                }
                #[cfg(not(unix))]
                {
                    return (from, at);
                }
            }
            #[cfg(unix)]
            Peer::Unix(_) => Peer::Udp(SocketAddr::from(([127, 0, 0, 1], 9))),
        };
        let e = node.send_to(b"x", &other).unwrap_err().to_string();
        assert!(e.contains("not an address of this socket's kind"), "{e}");
        (from, at)
    }

    #[test]
    fn udp_ends_talk_over_loopback_from_loopback() {
        let (from, at) = round_trip(&"udp:127.0.0.1:0".parse().unwrap());
        let Endpoint::Udp(a) = at else { panic!("{at}") };
        assert!(a.ip().is_loopback() && a.port() != 0, "{a}");
        // The plant's end is bound to loopback, not to every interface.
        assert!(
            matches!(from, Peer::Udp(p) if p.ip().is_loopback()),
            "{from}"
        );
        let taken = Listening::new(&"udp:127.0.0.1:0".parse().unwrap()).unwrap();
        let at = taken.local().unwrap();
        let e = Datagram::listen(&at).err().map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.starts_with(&format!("cannot listen on {at}: "))),
            "{e:?}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn unix_ends_talk_and_leave_no_socket_behind() {
        let d = scratch("unix");
        let path = d.join("node.sock");
        let at = Endpoint::Unix(path.clone());
        let (from, local) = round_trip(&at);
        assert_eq!(local, at);
        let plant = path.with_extension(format!("plant-{}", std::process::id()));
        assert_eq!(from, Peer::Unix(Some(plant.clone())));
        // Both ends are dropped: their paths are gone.
        assert!(!path.exists() && !plant.exists());
        // A socket an earlier run left is taken over.
        drop(std::os::unix::net::UnixDatagram::bind(&path).unwrap());
        assert!(path.exists());
        let again = Listening::new(&at).unwrap();
        assert_eq!(again.local().unwrap(), at);
        drop(again);
        assert!(!path.exists());
        // A path that cannot be looked at is refused as such.
        let under_file = Endpoint::Unix(d.join("notes").join("node.sock"));
        std::fs::write(d.join("notes"), b"notes").unwrap();
        let e = Listening::new(&under_file).err().map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.starts_with("cannot look at ")),
            "{e:?}"
        );
        // Anything else there is refused and left as it is.
        std::fs::write(&path, b"notes").unwrap();
        let e = Listening::new(&at).err().map(|e| e.to_string());
        assert!(
            e.as_deref().is_some_and(|e| e.contains("not a socket")),
            "{e:?}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"notes");
        let e = Datagram::connect(&Endpoint::Unix(d.join("nobody.sock")))
            .err()
            .map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.starts_with("cannot reach unix:")),
            "{e:?}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A message of `n` octets as the stream frames it: its header's length, then filler.
    fn framed(n: usize, fill: u8) -> Vec<u8> {
        let mut m = vec![fill; n];
        m[..HEADER_LEN].copy_from_slice(&[1, 1, n as u8, (n >> 8) as u8]);
        m
    }

    /// What the plant side writes, and how often it was flushed.
    #[derive(Clone, Default)]
    struct Sink(std::sync::Arc<std::sync::Mutex<(Vec<u8>, usize)>>);

    impl Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().0.extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            self.0.lock().unwrap().1 += 1;
            Ok(())
        }
    }

    #[test]
    fn a_stream_carries_messages_framed_by_their_length_and_reports_its_end() {
        let shortest = HEADER_LEN + TRAILER_LEN;
        let input = [
            framed(shortest, 0xa1),
            framed(MAX_MESSAGE, 0xb2),
            framed(40, 0xc3),
            framed(shortest, 0xd4)[..10].to_vec(),
        ]
        .concat();
        let sink = Sink::default();
        let mut s = Stream::new(std::io::Cursor::new(input), sink.clone());
        assert!(!s.paced());
        assert_eq!(s.timeout, Some(ANSWER_TIMEOUT));
        let mut buf = vec![0u8; MAX_MESSAGE];
        assert_eq!(s.recv(&mut buf).unwrap(), shortest);
        assert_eq!(buf[..shortest], framed(shortest, 0xa1)[..]);
        assert_eq!(s.recv(&mut buf).unwrap(), MAX_MESSAGE);
        assert_eq!(buf, framed(MAX_MESSAGE, 0xb2));
        // A message longer than the buffer is refused with both lengths.
        let mut small = [0u8; 39];
        assert!(matches!(
            s.recv(&mut small),
            Err(LinkError::Message(MessageError::Length {
                declared: 40,
                got: 39
            }))
        ));
        // A message cut short by the stream's end fails its read; then the stream has ended.
        assert!(matches!(s.recv(&mut buf), Err(LinkError::Io(..))));
        let e = s.recv(&mut buf).unwrap_err().to_string();
        assert_eq!(e, "the flight computer's stream has ended");
        s.set_timeout(None).unwrap();
        assert_eq!(s.timeout, None);
        let e = s.recv(&mut buf).unwrap_err().to_string();
        assert_eq!(e, "the flight computer's stream has ended");
        s.send(b"tick").unwrap();
        s.send(b" two").unwrap();
        assert_eq!(*sink.0.lock().unwrap(), (b"tick two".to_vec(), 2));
    }

    #[test]
    fn a_stream_refuses_a_length_no_message_has() {
        for n in [0, HEADER_LEN + TRAILER_LEN - 1, MAX_MESSAGE + 1, 0xffff] {
            let mut header = [1u8, 1, n as u8, (n >> 8) as u8].to_vec();
            header.resize(MAX_MESSAGE + 8, 0);
            let mut s = Stream::new(std::io::Cursor::new(header), Sink::default());
            let mut buf = vec![0u8; 2 * MAX_MESSAGE];
            assert!(
                matches!(
                    s.recv(&mut buf),
                    Err(LinkError::Message(MessageError::Length { declared, got: HEADER_LEN }))
                        if declared == n
                ),
                "{n}"
            );
            // The reader stopped there.
            assert!(matches!(s.recv(&mut buf), Err(LinkError::Start(_))), "{n}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_silent_stream_times_out_at_its_timeout() {
        let (r, w) = std::os::unix::net::UnixStream::pair().unwrap();
        let mut s = Stream::new(r, Sink::default());
        s.set_timeout(Some(WallDuration::from_millis(30))).unwrap();
        assert_eq!(s.timeout, Some(WallDuration::from_millis(30)));
        let t = std::time::Instant::now();
        let mut buf = [0u8; 64];
        assert!(matches!(s.recv(&mut buf), Err(LinkError::Timeout(_))));
        assert!(t.elapsed() >= WallDuration::from_millis(30));
        drop(w);
    }

    #[test]
    fn fresh_keys_and_numbers_differ() {
        let (a, b) = (fresh_key().unwrap(), fresh_key().unwrap());
        assert_ne!(a, b);
        assert_ne!(random_u64().unwrap(), random_u64().unwrap());
    }
}
