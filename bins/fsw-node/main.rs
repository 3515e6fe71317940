//! `fsw-node`: the flight computer as a process. It runs the same `FlightSoftware<ArlGnc>`
//! as the simulator's in-process path, the same loop as the firmware ([`fsw::node::Node`]),
//! against a datagram socket: it listens, takes its configuration from the first message of a
//! run (robot model, calibration, the scenario's control settings and known object), answers
//! every tick, and reports its own digest of the frames when the run stops.
//!
//! ```sh
//! (umask 077; od -An -tx1 -N32 /dev/urandom | tr -d ' \n' > lab.key)   # a key, mode 600
//! fsw-node --listen udp:127.0.0.1:4000 --key-file lab.key   # serve runs until stopped
//! fsw-sim --connect udp:127.0.0.1:4000 --key-file lab.key   # fly against it
//! ```
//!
//! Every message carries a MAC with the key (`--key-file -`: read from standard input, as
//! `fsw-sim --fsw process` hands a fresh one to each node it starts); a message failing any
//! check is dropped and counted. The node serves one peer at a time: while a run is served, a
//! second client's configuration is answered "busy" and the run is untouched.
//!
//! A run that flies the space link's frames (`ground_link.space_link = "frames"`) has its TC
//! frames checked, decrypted and sequenced here (SDLS, FARM-1) and its TM frames built here,
//! under the key of `--sdls-key-file` (64 hexadecimal digits, mode 600, optionally followed by
//! the first TM frame's anti-replay number in hexadecimal; `-`: the line after the link key on
//! standard input). Without it the public test key is used, as `fsw-sim` does without one.
//!
//! Its first line on standard output says where it listens (`fsw-node: listening on ADDR`, with
//! the port a `:0` address was given); everything after goes to standard error. Exit status: 0
//! after the runs asked for, 1 when a run failed with `--once`, 2 for bad arguments, a key file
//! refused or a socket it cannot open.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use fsw::node::{LinkKey, NoMeter, Node, Step};
use link::{Endpoint, LISTENING, LinkError, Listening, Peer, random_u64, read_key_file};

/// The longest `--idle-timeout` (s): a day.
const IDLE_MAX_S: f64 = 86_400.0;

/// The flight computer as a process: the flight software against a datagram socket.
#[derive(Parser, Debug)]
#[command(name = "fsw-node", version, about, long_about)]
struct Args {
    /// Where to listen: udp:HOST:PORT (port 0: any free one) or unix:PATH. An address other
    /// than loopback serves other machines, and is warned about.
    #[arg(long, value_name = "ADDR", default_value = "udp:127.0.0.1:0")]
    listen: String,

    /// The link key: a file of 64 hexadecimal digits, mode 600 (readable by its owner alone);
    /// `-` reads it from standard input.
    #[arg(long, value_name = "FILE")]
    key_file: PathBuf,

    /// The space link's SDLS key: a file of 64 hexadecimal digits (AES-256), mode 600,
    /// optionally followed by the first TM frame's anti-replay sequence number (hexadecimal);
    /// `-` reads it from standard input, on the line after the link key. Default: the public
    /// test key.
    #[arg(long, value_name = "FILE")]
    sdls_key_file: Option<PathBuf>,

    /// Serve one run, then exit.
    #[arg(long)]
    once: bool,

    /// Give up on a run after this many seconds without a message (default: wait for ever);
    /// more than 0, at most a day.
    #[arg(long, value_name = "S", value_parser = idle_seconds)]
    idle_timeout: Option<f64>,
}

fn idle_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if !v.is_finite() || v <= 0.0 || v > IDLE_MAX_S {
        return Err(format!(
            "{s} s: give a number of seconds above 0 and at most {IDLE_MAX_S} (a day)"
        ));
    }
    Ok(v)
}

/// Standard input's lines, read once: the keys given as `-`.
fn stdin_lines(args: &Args) -> Result<Vec<Vec<u8>>, String> {
    let wanted = usize::from(args.key_file.as_os_str() == "-")
        + usize::from(
            args.sdls_key_file
                .as_ref()
                .is_some_and(|f| f.as_os_str() == "-"),
        );
    if wanted == 0 {
        return Ok(Vec::new());
    }
    let mut text = Vec::new();
    std::io::stdin()
        .take(512)
        .read_to_end(&mut text)
        .map_err(|e| format!("standard input: {e}"))?;
    Ok(text.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect())
}

fn key(args: &Args, lines: &[Vec<u8>]) -> Result<LinkKey, String> {
    if args.key_file.as_os_str() == "-" {
        let text = lines.first().map_or(&[][..], Vec::as_slice);
        return LinkKey::from_hex(text).map_err(|e| format!("standard input: not a link key: {e}"));
    }
    read_key_file(&args.key_file)
}

/// The space link's key and first TM anti-replay number (from the clock when not given).
fn space_key(args: &Args, lines: &[Vec<u8>]) -> Result<([u8; 32], u64), String> {
    let (text, shown) = match &args.sdls_key_file {
        None => {
            eprintln!(
                "fsw-node: the space link (for runs that fly frames) is keyed with the built-in                  TEST key, which is public (give --sdls-key-file for a secret one)"
            );
            return Ok((fsw::node::spacelink::TEST_KEY, clock_arsn()));
        }
        Some(f) if f.as_os_str() == "-" => {
            // The link key's line first when it came this way too.
            let at = usize::from(args.key_file.as_os_str() == "-");
            (
                lines.get(at).cloned().unwrap_or_default(),
                "standard input".to_string(),
            )
        }
        Some(f) => {
            let shown = f.display().to_string();
            let meta = std::fs::metadata(f).map_err(|e| format!("{shown}: {e}"))?;
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let mode = meta.permissions().mode() & 0o777;
                if mode & 0o077 != 0 {
                    return Err(format!(
                        "{shown}: the key file is readable by others (mode {mode:03o}); make it \
                         the owner's alone: chmod 600 {shown}"
                    ));
                }
            }
            if meta.len() > 256 {
                return Err(format!("{shown}: longer than a key file"));
            }
            (
                std::fs::read(f).map_err(|e| format!("{shown}: {e}"))?,
                shown,
            )
        }
    };
    let (key, arsn) = fsw::node::spacelink::parse_space_key(&text)
        .map_err(|e| format!("{shown}: not a space link key: {e}"))?;
    Ok((key, arsn.unwrap_or_else(clock_arsn)))
}

/// A first anti-replay number above any an earlier run on this machine used: microseconds
/// since 1970.
fn clock_arsn() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_micros() as u64)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let at: Endpoint = match args.listen.parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fsw-node: --listen {e}");
            return ExitCode::from(2);
        }
    };
    let lines = match stdin_lines(&args) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("fsw-node: {e}");
            return ExitCode::from(2);
        }
    };
    let key = match key(&args, &lines) {
        Ok(k) => k,
        Err(e) => {
            eprintln!("fsw-node: --key-file {e}");
            return ExitCode::from(2);
        }
    };
    let space = match space_key(&args, &lines) {
        Ok(k) => k,
        Err(e) => {
            eprintln!("fsw-node: --sdls-key-file {e}");
            return ExitCode::from(2);
        }
    };
    if let Endpoint::Udp(a) = &at
        && !a.ip().is_loopback()
    {
        eprintln!(
            "fsw-node: warning: listening on {a}, not loopback: other machines can reach this \
             flight computer (messages without the key are dropped)"
        );
    }
    let mut link = match Listening::new(&at) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("fsw-node: {e}");
            return ExitCode::from(2);
        }
    };
    let timeout = args.idle_timeout.map(Duration::from_secs_f64);
    if let Err(e) = link.set_timeout(timeout) {
        eprintln!("fsw-node: {e}");
        return ExitCode::from(2);
    }
    let shown = link.local().map_or(at.to_string(), |a| a.to_string());
    {
        let mut out = std::io::stdout();
        let _ = writeln!(out, "{LISTENING}{shown}");
        let _ = out.flush();
    }
    // Everything the loop needs, allocated once before it: the loop itself allocates nothing.
    let mut node = Box::new(Node::new());
    let Ok(nonce) = random_u64() else {
        eprintln!("fsw-node: no random number for the session");
        return ExitCode::from(2);
    };
    node.set_key(key, nonce);
    node.set_space_link(&space.0, space.1);
    let mut peer: Option<Peer> = None;
    loop {
        let (n, from) = match link.recv_from(node.inbox()) {
            Ok(r) => r,
            Err(LinkError::Timeout(_)) => {
                eprintln!(
                    "fsw-node: run ended: no message for {} s",
                    args.idle_timeout.unwrap_or_default()
                );
                node.abandon();
                peer = None;
                if args.once {
                    return ExitCode::from(1);
                }
                continue;
            }
            Err(e) => {
                eprintln!("fsw-node: {e}");
                return ExitCode::from(1);
            }
        };
        if let Some(p) = peer.as_ref().filter(|p| **p != from) {
            // Another client while a run is served: refused, the run untouched.
            if let Some(len) = node.refuse(n) {
                eprintln!("fsw-node: refused {from}: serving a run for {p}");
                let _ = link.send_to(node.outbox(len), &from);
            }
            continue;
        }
        let step = match node.step(n, &mut NoMeter) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("fsw-node: could not answer: {e}");
                continue;
            }
        };
        let (len, end) = match step {
            Step::Dropped(_) => continue,
            Step::Ready(len, Ok(())) => {
                peer = Some(from.clone());
                (len, None)
            }
            Step::Reply(len) => (len, None),
            Step::Ready(len, Err(e)) => {
                eprintln!("fsw-node: run refused: {e}");
                (len, Some(false))
            }
            Step::Done(len, s) => {
                eprintln!(
                    "fsw-node: run done: {} ticks, frame digest {:016x}, sensor frames refused \
                     {}, lost {}, messages dropped {}, other clients refused {}",
                    s.ticks,
                    s.digest,
                    s.refused,
                    s.lost,
                    s.dropped,
                    node.busy()
                );
                (len, Some(true))
            }
        };
        if let Err(e) = link.send_to(node.outbox(len), &from) {
            eprintln!("fsw-node: {e}");
        }
        if let Some(ok) = end {
            peer = None;
            if let Ok(nonce) = random_u64() {
                node.set_nonce(nonce);
            }
            if args.once {
                return if ok {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::from(1)
                };
            }
        }
    }
}
