//! `fsw-node`: the flight computer as a process. It runs the same `FlightSoftware<ArlGnc>`
//! as the simulator's in-process path, the same loop as the firmware ([`fsw::node::Node`]),
//! against a datagram socket: it listens, takes its configuration from the first message of a
//! run (robot model, calibration, the scenario's control settings and known object), answers
//! every tick, and reports its own digest of the frames when the run stops.
//!
//! ```sh
//! fsw-node --listen udp:127.0.0.1:4000          # serve runs until stopped
//! fsw-sim --connect udp:127.0.0.1:4000          # fly against it
//! ```
//!
//! Its first line on standard output says where it listens (`fsw-node: listening on ADDR`, with
//! the port a `:0` address was given); everything after goes to standard error. Exit status: 0
//! after the runs asked for, 1 when a run failed with `--once`, 2 for bad arguments or a socket
//! it cannot open.

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use fsw::node::{NoMeter, Node};
use link::{Endpoint, LISTENING, Listening};

/// The flight computer as a process: the flight software against a datagram socket.
#[derive(Parser, Debug)]
#[command(name = "fsw-node", version, about, long_about)]
struct Args {
    /// Where to listen: udp:HOST:PORT (port 0: any free one) or unix:PATH.
    #[arg(long, value_name = "ADDR", default_value = "udp:127.0.0.1:0")]
    listen: String,

    /// Serve one run, then exit.
    #[arg(long)]
    once: bool,

    /// Give up on a run after this many seconds without a message (default: wait for ever).
    #[arg(long, value_name = "S")]
    idle_timeout: Option<f64>,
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
    let mut link = match Listening::new(&at) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("fsw-node: {e}");
            return ExitCode::from(2);
        }
    };
    let timeout = args
        .idle_timeout
        .filter(|s| s.is_finite() && *s > 0.0)
        .map(Duration::from_secs_f64);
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
    loop {
        match node.serve(&mut link, &mut NoMeter) {
            Ok(s) => {
                eprintln!(
                    "fsw-node: run done: {} ticks, frame digest {:016x}, sensor frames refused {}, lost {}",
                    s.ticks, s.digest, s.refused, s.lost
                );
                if args.once {
                    return ExitCode::SUCCESS;
                }
            }
            Err(e) => {
                eprintln!("fsw-node: run ended: {e}");
                if args.once {
                    return ExitCode::from(1);
                }
            }
        }
    }
}
