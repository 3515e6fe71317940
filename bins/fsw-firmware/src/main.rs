//! The flight computer on a board: the same `FlightSoftware<ArlGnc>` and the same loop
//! as `fsw-node` ([`fsw::node::Node`]), built for the Cortex-M7 (`thumbv7em-none-eabihf`,
//! `-C target-cpu=cortex-m7`: double precision in the FPU), booting on QEMU's `mps2-an500`.
//!
//! The link is semihosting file I/O on two host FIFOs, `fsw.in` (the plant's messages) and
//! `fsw.out` (the flight computer's), opened relative to QEMU's working directory; the run's
//! link key is read first from `fsw.key` (64 hexadecimal digits, written by the plant side for
//! this boot alone), then the space link's from `sdls.key` if the run flies frames (64
//! hexadecimal digits, a space, the first TM frame's anti-replay number in 16: the robot's
//! end of the link, SDLS, FARM-1 and TM framing, then runs here). A semihosting
//! call stops the guest until the host answers, so each tick waits for its sensor frame:
//! lockstep with no clock of its own.
//!
//! There is no allocator: nothing in the flight software needs one, and the link would fail if
//! anything did. The cost of each base tick is measured on SysTick; under QEMU's `-icount
//! shift=0` virtual time advances one nanosecond per instruction, so SysTick counts
//! instructions, in units measured at boot on a loop of known length.

#![no_std]
#![no_main]

use core::cell::UnsafeCell;
use core::panic::PanicInfo;

use cortex_m_rt::entry;
use fsw::exec::FAST;
use fsw::node::{KEY_LEN, LinkKey, Meter, MeterFigures, Node, Transport};
use fsw::sched::DueSet;

mod semihosting;

/// The link: one message at a time from `fsw.in`, one to `fsw.out`, framed by the length in
/// each message's header.
struct Fifos {
    rx: usize,
    tx: usize,
}

/// What failed on the link.
#[derive(Debug)]
enum LinkFault {
    /// The host closed its end, or a read failed.
    Read,
    /// A message's header gives a length that is not a message's.
    Length,
    /// A write failed.
    Write,
}

impl Transport for Fifos {
    type Error = LinkFault;

    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkFault> {
        let mut header = [0u8; fsw::node::HEADER_LEN];
        if !semihosting::read_exact(self.rx, &mut header) {
            return Err(LinkFault::Read);
        }
        let n = fsw::node::declared_length(&header);
        if n < header.len() + 4 || n > buf.len() {
            return Err(LinkFault::Length);
        }
        buf[..header.len()].copy_from_slice(&header);
        if !semihosting::read_exact(self.rx, &mut buf[header.len()..n]) {
            return Err(LinkFault::Read);
        }
        Ok(n)
    }

    fn send(&mut self, msg: &[u8]) -> Result<(), LinkFault> {
        if semihosting::write(self.tx, msg) {
            Ok(())
        } else {
            Err(LinkFault::Write)
        }
    }
}

mod systick;

/// Instructions per base tick with the fast group due, from SysTick.
struct TickMeter {
    per_count: u64,
    start: u32,
    figures: MeterFigures,
}

impl Meter for TickMeter {
    fn start(&mut self) {
        self.start = systick::now();
    }

    fn stop(&mut self, due: DueSet) {
        let counts = systick::elapsed(self.start, systick::now());
        if self.per_count == 0 || !due.contains(FAST) {
            return;
        }
        let n = u64::from(counts) * self.per_count;
        let f = &mut self.figures;
        f.ticks += 1;
        f.total += n;
        f.max = f.max.max(n);
    }

    fn figures(&self) -> MeterFigures {
        self.figures
    }
}

/// The flight computer's state, in RAM from boot (`Node::new` is a constant).
struct Slot(UnsafeCell<Node>);

// SAFETY: one core, no interrupts that touch it; `main` takes the only reference.
unsafe impl Sync for Slot {}

static NODE: Slot = Slot(UnsafeCell::new(Node::new()));

#[entry]
fn main() -> ! {
    systick::start();
    let per_count = systick::instructions_per_count();
    semihosting::print(
        b"fsw-firmware: Cortex-M7 up; reading fsw.key, opening fsw.in and fsw.out\n\0",
    );
    let mut hex = [0u8; 2 * KEY_LEN];
    let key = semihosting::open(b"fsw.key\0", semihosting::READ)
        .filter(|&k| semihosting::read_exact(k, &mut hex))
        .and_then(|_| LinkKey::from_hex(&hex).ok());
    let Some(key) = key else {
        semihosting::print(b"fsw-firmware: no link key in fsw.key\n\0");
        semihosting::exit(false);
    };
    let (Some(rx), Some(tx)) = (
        semihosting::open(b"fsw.in\0", semihosting::READ),
        semihosting::open(b"fsw.out\0", semihosting::WRITE),
    ) else {
        semihosting::print(b"fsw-firmware: the host's FIFOs cannot be opened\n\0");
        semihosting::exit(false);
    };
    // SAFETY: the only reference to NODE, taken once here.
    let node = unsafe { &mut *NODE.0.get() };
    // The key is this boot's alone: a nonce of 0 keeps the plant's proposed session.
    node.set_key(key, 0);
    // The space link's key and first TM sequence number, when the run flies frames.
    let mut text = [0u8; 2 * KEY_LEN + 1 + 16];
    if let Some(f) = semihosting::open(b"sdls.key\0", semihosting::READ) {
        match semihosting::read_exact(f, &mut text)
            .then(|| fsw::node::spacelink::parse_space_key(&text).ok())
            .flatten()
        {
            Some((k, arsn)) => {
                if node.set_space_link(&k, arsn.unwrap_or(1)) {
                    semihosting::print(b"fsw-firmware: space link keyed from sdls.key\n\0");
                } else {
                    semihosting::print(
                        b"fsw-firmware: this image has no space link (build it with --features space-link)\n\0",
                    );
                }
            }
            None => semihosting::print(b"fsw-firmware: sdls.key holds no space link key\n\0"),
        }
    }
    let mut link = Fifos { rx, tx };
    let mut meter = TickMeter {
        per_count,
        start: 0,
        figures: MeterFigures::default(),
    };
    match node.serve(&mut link, &mut meter) {
        Ok(_) => {
            semihosting::print(b"fsw-firmware: run done\n\0");
            semihosting::exit(true)
        }
        Err(_) => {
            semihosting::print(b"fsw-firmware: the run ended on a link or configuration error\n\0");
            semihosting::exit(false)
        }
    }
}

/// The firmware as flown: a panic, should one be reached, reports and ends the run.
#[cfg(not(feature = "no-panic"))]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    semihosting::print(b"fsw-firmware: panic\n\0");
    semihosting::exit(false)
}

/// Panic-free by construction (`--features no-panic`): the handler calls a symbol that no
/// object defines, so the image links only once the optimiser has removed every path to a
/// panic. `.ci/panic-paths` counts the paths still left.
#[cfg(feature = "no-panic")]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    unsafe extern "C" {
        /// Never defined: referenced only while a panic path is left in the image.
        fn fsw_firmware_has_a_reachable_panic_path() -> !;
    }
    // SAFETY: the link fails while this call is reachable, so it never runs.
    unsafe { fsw_firmware_has_a_reachable_panic_path() }
}
