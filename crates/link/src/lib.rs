//! The link between the plant's side and a flight computer process: the transports that carry
//! [`fsw::node`]'s messages (a UDP or Unix datagram socket, a byte stream each way), the
//! addresses they are opened at, and why one failed. The flight computer's process
//! (`fsw-node`) is built from this crate and `fsw` alone: none of the simulator's crates.

use std::io::{Read, Write};
use std::net::{SocketAddr, UdpSocket};
#[cfg(unix)]
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::time::Duration as WallDuration;

use fsw::node::{BootError, HEADER_LEN, MessageError, Transport, declared_length};

/// How long the plant side waits for the flight computer's answer before it gives up on it
/// (lockstep): long enough for a loaded 2-core machine, short enough to notice a dead one.
pub const ANSWER_TIMEOUT: WallDuration = WallDuration::from_secs(20);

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
                let _ = std::fs::remove_file(p);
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
                let local: SocketAddr = if a.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }
                    .parse()
                    .map_err(|e| LinkError::Start(format!("{e}")))?;
                let s = UdpSocket::bind(local).map_err(io("cannot open a UDP socket"))?;
                s.connect(a).map_err(io(format!("cannot reach udp:{a}")))?;
                Datagram::Udp(s)
            }
            #[cfg(unix)]
            Endpoint::Unix(p) => {
                let mine = p.with_extension(format!("plant-{}", std::process::id()));
                let _ = std::fs::remove_file(&mine);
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

impl Drop for Datagram {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Datagram::Unix(_, Some(p)) = self {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The flight computer's side of a [`Datagram`]: answers the address of the last datagram.
pub struct Listening {
    socket: Datagram,
    peer: Option<Peer>,
}

enum Peer {
    Udp(SocketAddr),
    #[cfg(unix)]
    Unix(PathBuf),
}

impl Listening {
    /// Listens on `at`.
    pub fn new(at: &Endpoint) -> Result<Self, LinkError> {
        Ok(Self {
            socket: Datagram::listen(at)?,
            peer: None,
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
}

impl Transport for Listening {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match &self.socket {
            Datagram::Udp(s) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                self.peer = Some(Peer::Udp(from));
                Ok(n)
            }
            #[cfg(unix)]
            Datagram::Unix(s, _) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                self.peer = from.as_pathname().map(|p| Peer::Unix(p.to_path_buf()));
                Ok(n)
            }
        }
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        match (&self.socket, &self.peer) {
            (Datagram::Udp(s), Some(Peer::Udp(to))) => {
                s.send_to(msg, to).map(|_| ()).map_err(io("send"))
            }
            #[cfg(unix)]
            (Datagram::Unix(s, _), Some(Peer::Unix(to))) => {
                s.send_to(msg, to).map(|_| ()).map_err(io("send"))
            }
            _ => Err(LinkError::Start(
                "no one to answer: the plant's socket has no address".into(),
            )),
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
/// length in its header.
pub struct Stream<R: Read, W: Write> {
    /// Where the flight side's messages come from.
    pub rx: R,
    /// Where the plant side's messages go.
    pub tx: W,
}

impl<R: Read, W: Write> Transport for Stream<R, W> {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let mut header = [0u8; HEADER_LEN];
        self.rx
            .read_exact(&mut header)
            .map_err(io("read from the flight computer"))?;
        let n = declared_length(&header);
        if !(HEADER_LEN + 4..=buf.len()).contains(&n) {
            return Err(LinkError::Message(MessageError::Length {
                declared: n,
                got: HEADER_LEN,
            }));
        }
        buf[..HEADER_LEN].copy_from_slice(&header);
        self.rx
            .read_exact(&mut buf[HEADER_LEN..n])
            .map_err(io("read from the flight computer"))?;
        Ok(n)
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
}

impl Timed for Datagram {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        Datagram::set_timeout(self, t)
    }
}

impl<R: Read, W: Write> Timed for Stream<R, W> {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        match t {
            Some(t) if t < ANSWER_TIMEOUT => Err(LinkError::Start(
                "the emulated board's FIFOs cannot be paced by the wall clock; fly it in \
                 lockstep"
                    .into(),
            )),
            _ => Ok(()),
        }
    }
}

/// The line `fsw-node` prints once it listens: `fsw-node: listening on udp:127.0.0.1:4000`.
pub const LISTENING: &str = "fsw-node: listening on ";
