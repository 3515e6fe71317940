//! The laboratory link's MAC on the Cortex-M7 (`fsw::node::auth`, keyed BLAKE2s-128), counted in
//! instructions the way the fast tick is (SysTick under QEMU's `-icount shift=0`): checking a
//! tick message as the flight side receives it (a sensor frame, no telecommand: 176 bytes), and
//! sealing a reply without telemetry (80 bytes) and one with a housekeeping packet's worth
//! (300 bytes). The flight side does one check and one seal per base tick.
//!
//! Then the space link's on the robot's end (`fsw::protocol::frames::onboard`, AES-256-GCM):
//! checking, decrypting and sequencing one TC frame carrying a `noop` (FARM-1 included), and
//! filling and sealing one 187-octet TM frame with two housekeeping reports and the CLCW; and
//! the key schedule of a run's start (both associations).
//!
//! Built and run as CI does for `spatial_step`: `cargo build --release --bin link_mac` here,
//! then QEMU `mps2-an500` with `-icount shift=0`; it prints the counts and exits 0.

#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use fsw::node::{KEY_LEN, LinkKey, Trailer};

#[allow(dead_code)]
#[path = "../semihosting.rs"]
mod semihosting;

#[path = "../systick.rs"]
mod systick;

#[path = "../print_count.rs"]
mod print_count;
use print_count::print_count;

/// The largest count over 20 runs of `f` (instructions).
fn count(per_count: u64, mut f: impl FnMut(u32) -> bool) -> u64 {
    let mut max = 0;
    for i in 0..20 {
        let start = systick::now();
        let ok = f(i);
        let n = u64::from(systick::elapsed(start, systick::now())) * per_count;
        if !ok {
            semihosting::print(b"link_mac: a sealed message did not open\n\0");
            semihosting::exit(false);
        }
        max = max.max(n);
    }
    max
}

#[entry]
fn main() -> ! {
    systick::start();
    let per_count = systick::instructions_per_count();
    if per_count == 0 {
        semihosting::print(b"link_mac: no instruction counting (run under -icount shift=0)\n\0");
        semihosting::exit(false);
    }
    let key = LinkKey::new(&[0x5a; KEY_LEN]);
    let mut tick = [0u8; 176];
    let mut reply = [0u8; 300];
    for (i, b) in tick.iter_mut().chain(reply.iter_mut()).enumerate() {
        *b = i as u8;
    }
    let trailer = |counter| Trailer {
        session: 0x0123_4567_89ab_cdef,
        counter,
    };
    key.seal(&mut tick, trailer(1));
    let open = count(per_count, |_| key.open(&tick).is_ok());
    let seal_short = count(per_count, |i| {
        key.seal(&mut reply[..80], trailer(i));
        true
    });
    let seal_long = count(per_count, |i| {
        key.seal(&mut reply, trailer(i));
        true
    });
    if key.open(&reply) != Ok(trailer(19)) || key.open(&tick) != Ok(trailer(1)) {
        semihosting::print(b"link_mac: a sealed message did not open\n\0");
        semihosting::exit(false);
    }
    print_count(
        b"link_mac: instructions to check a 176-byte tick, max \0",
        open,
    );
    print_count(
        b"link_mac: instructions to seal an 80-byte reply, max \0",
        seal_short,
    );
    print_count(
        b"link_mac: instructions to seal a 300-byte reply, max \0",
        seal_long,
    );
    space_link(per_count);
    semihosting::exit(true)
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    semihosting::print(b"link_mac: panic\n\0");
    semihosting::exit(false)
}

/// The space link's costs on the robot's end.
fn space_link(per_count: u64) {
    use fsw::protocol::frames::onboard::{OnboardLink, downlink_sa, uplink_sa};
    use fsw::protocol::frames::sdls::SecurityAssociation;
    use fsw::protocol::frames::tc::{self, FrameType};
    use fsw::protocol::frames::tm::TM_FRAME_LEN;

    let key = [0x33; 32];
    let (up, down) = (uplink_sa(&key), downlink_sa(&key));
    let mut ground = SecurityAssociation::new(&up, 1, None);
    let noop = fsw::pus::encode_tc(1, &fsw::cmd::Command::NoOp {});
    // FARM-1 started with a Set V(R) 0, then 20 frames numbered 0..19, as the ground sends them.
    let mut frames = [[0u8; tc::FRAME_MAX]; 21];
    let mut lens = [0usize; 21];
    for (k, (f, n)) in frames.iter_mut().zip(lens.iter_mut()).enumerate() {
        let w = match k {
            0 => tc::write_secured(FrameType::Bc, 0, &[0x82, 0, 0], &mut ground, f),
            _ => tc::write_secured(FrameType::Ad, (k - 1) as u8, &noop, &mut ground, f),
        };
        *n = w.unwrap_or(0);
    }
    let start = systick::now();
    let mut robot = OnboardLink::new(&up, &down, 1);
    let schedule = u64::from(systick::elapsed(start, systick::now())) * per_count;
    let _ = robot.receive(&frames[0][..lens[0]], true);
    let check = count(per_count, |i| {
        let k = i as usize + 1;
        robot.receive(&frames[k][..lens[k]], true) == Some(&noop[..])
    });
    // Two housekeeping reports (status, 44 octets each) in one frame.
    let mut hk = [0u8; 44];
    hk[..9].copy_from_slice(&[0x08, 0x65, 0xC0, 0, 0, 37, 0x20, 3, 25]);
    let mut out = [0u8; TM_FRAME_LEN];
    let seal = count(per_count, |_| {
        robot.take(&hk);
        robot.take(&hk);
        robot.next_frame(0, &mut out).is_some()
    });
    print_count(
        b"link_mac: instructions to check, decrypt and sequence a TC frame (SDLS, FARM-1), max \0",
        check,
    );
    print_count(
        b"link_mac: instructions to fill and seal a TM frame (SDLS, CLCW), max \0",
        seal,
    );
    print_count(
        b"link_mac: instructions for a run's start (both associations' AES-256 key schedules) \0",
        schedule,
    );
}
