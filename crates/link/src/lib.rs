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
    fn fresh_keys_and_numbers_differ() {
        let (a, b) = (fresh_key().unwrap(), fresh_key().unwrap());
        assert_ne!(a, b);
        assert_ne!(random_u64().unwrap(), random_u64().unwrap());
    }
}
