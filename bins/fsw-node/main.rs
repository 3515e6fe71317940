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

fn key(args: &Args) -> Result<LinkKey, String> {
    if args.key_file.as_os_str() == "-" {
        let mut text = Vec::new();
        std::io::stdin()
            .take(256)
            .read_to_end(&mut text)
            .map_err(|e| format!("standard input: {e}"))?;
        return LinkKey::from_hex(&text)
            .map_err(|e| format!("standard input: not a link key: {e}"));
    }
    read_key_file(&args.key_file)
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
    let key = match key(&args) {
        Ok(k) => k,
        Err(e) => {
            eprintln!("fsw-node: --key-file {e}");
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
