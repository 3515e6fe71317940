//! The logger's live view: a server on the address asked for (the OS's port for port 0), a clear
//! error for an address it cannot have, and no trace of either once finished.

mod common;

use std::net::{SocketAddr, TcpStream};

use common::scratch_dir;
use tools::{LogError, LogEvent, Logger, LoggerOptions, Severity};

fn live(addr: SocketAddr) -> LoggerOptions {
    LoggerOptions {
        live: Some(addr),
        ..LoggerOptions::default()
    }
}

#[test]
fn the_live_view_listens_while_logging_and_stops_on_finish() {
    let dir = scratch_dir("live");
    let any_port: SocketAddr = "127.0.0.1:0".parse().expect("address");
    let logger = Logger::create(dir.join("live.mcap"), live(any_port)).expect("create");
    let addr = logger.live_addr().expect("listening");
    assert!(addr.ip().is_loopback() && addr.port() != 0, "{addr}");
    TcpStream::connect(addr).expect("the server accepts");

    // The port is taken: a second logger on it is refused with the address, and leaves no file.
    let other = dir.join("other.mcap");
    match Logger::create(&other, live(addr)) {
        Err(e @ LogError::Live { .. }) => assert!(e.to_string().contains(&addr.to_string()), "{e}"),
        other => panic!("expected a live view error, got {other:?}"),
    }
    let left = std::fs::read_dir(&*dir).expect("dir").count();
    assert_eq!(left, 1, "only the first logger's partial file");

    logger
        .log_event(1, LogEvent::new(Severity::Info, "test", "served"))
        .expect("log");
    let stats = logger.finish().expect("finish");
    assert_eq!(stats.messages, 1);
    assert!(TcpStream::connect(addr).is_err(), "the server is gone");
}
