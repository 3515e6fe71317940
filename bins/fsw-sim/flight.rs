//! `fsw-sim`'s choice of where the flight software runs, and what the summary says of it.

use std::path::PathBuf;

use freeflyer::link::{Endpoint, LinkKind, Placement, node_beside_me};
use freeflyer::run::Report;

/// Where the flight software runs (`--fsw`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Where {
    /// In this process, called directly (the default and the fastest).
    Inproc,
    /// In an `fsw-node` process started for the run, over a socket (`--link`).
    Process,
    /// On the emulated Cortex-M7 (QEMU mps2-an500), over FIFOs; builds the firmware if needed.
    Qemu,
}

/// The socket to a flight computer process (`--link`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Link {
    /// UDP on 127.0.0.1.
    Udp,
    /// A Unix datagram socket.
    Unix,
}

/// The placement the arguments ask for.
pub fn placement(
    fsw: Where,
    link: Link,
    connect: Option<&str>,
    key_file: Option<PathBuf>,
    node: Option<PathBuf>,
    firmware: Option<PathBuf>,
) -> Result<Placement, String> {
    if let Some(at) = connect {
        let at: Endpoint = at.parse().map_err(|e| format!("--connect {e}"))?;
        let key = key_file.ok_or(
            "--connect needs --key-file FILE: the key the flight computer was started with \
             (fsw-node --key-file FILE)",
        )?;
        freeflyer::link::read_key_file(&key).map_err(|e| format!("--key-file {e}"))?;
        if let Endpoint::Udp(a) = &at
            && !a.ip().is_loopback()
        {
            eprintln!(
                "fsw-sim: warning: --connect {a} is not loopback: the link leaves this machine \
                 (authenticated, not encrypted)"
            );
        }
        return Ok(Placement::Connect(at, key));
    }
    if key_file.is_some() {
        return Err(
            "--key-file goes with --connect (every other placement makes its own key)".into(),
        );
    }
    Ok(match fsw {
        Where::Inproc => Placement::InProcess,
        Where::Process => Placement::Process {
            link: match link {
                Link::Udp => LinkKind::Udp,
                Link::Unix => LinkKind::Unix,
            },
            node: node.unwrap_or_else(node_beside_me),
        },
        Where::Qemu => freeflyer::qemu::placement(firmware)?,
    })
}

/// The summary's lines on the flight computer and its link.
pub fn summary_lines(r: &Report) -> Vec<String> {
    let mut out = vec![format!(
        "  flight software: {}; frame digest {:016x}",
        r.placement, r.digest
    )];
    if let Some(s) = &r.remote {
        let agrees = if s.digest == r.digest {
            "the same digest".to_string()
        } else if r.link.lost > 0 {
            format!(
                "a different digest, {} of its answers having missed their deadline",
                r.link.lost
            )
        } else {
            "A DIFFERENT DIGEST".to_string()
        };
        out.push(format!(
            "  the flight computer ran {} ticks and computed {agrees} ({:016x}); sensor frames \
             it refused {}, lost on the way {}; link messages it dropped {}",
            s.ticks, s.digest, s.refused, s.lost, s.dropped
        ));
        if s.meter.ticks > 0 {
            let mean = s.meter.total as f64 / s.meter.ticks as f64;
            out.push(format!(
                "  instructions per fast tick: mean {mean:.0}, max {} over {} fast ticks: \
                 {:.0} µs mean, {:.0} µs max on a 480 MHz Cortex-M7 at one instruction per cycle",
                s.meter.max,
                s.meter.ticks,
                mean / 480.0,
                s.meter.max as f64 / 480.0
            ));
        }
    }
    let l = &r.link;
    out.push(format!(
        "  flight tick round trip (wall): p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; late (over \
         1 ms) {}, lost (no answer within 5 ms, real time only) {}, late answers thrown away {}; \
         sensor frames dropped by the scenario {}",
        l.p50 * 1e6,
        l.p99 * 1e6,
        l.max * 1e6,
        l.late,
        l.lost,
        l.discarded,
        l.dropped
    ));
    if let Some(e) = &r.link_error {
        out.push(format!("  LINK FAILED: {e}"));
    }
    out
}
