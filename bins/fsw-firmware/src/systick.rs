//! SysTick as a free-running 24-bit down-counter on the processor clock.

const CSR: *mut u32 = 0xE000_E010 as *mut u32;
const RVR: *mut u32 = 0xE000_E014 as *mut u32;
const CVR: *mut u32 = 0xE000_E018 as *mut u32;
/// The counter's range.
pub const MASK: u32 = 0x00FF_FFFF;

/// Starts the counter: full range, processor clock, no interrupt.
pub fn start() {
    // SAFETY: SysTick's architectural registers on every Armv7-M core; nothing else in
    // this firmware uses SysTick.
    unsafe {
        RVR.write_volatile(MASK);
        CVR.write_volatile(0);
        CSR.write_volatile(0b101);
    }
}

/// The current count.
pub fn now() -> u32 {
    // SAFETY: as above; a read has no side effect.
    unsafe { CVR.read_volatile() & MASK }
}

/// Counts from `earlier` to `later` (it counts down, and wraps).
pub fn elapsed(earlier: u32, later: u32) -> u32 {
    earlier.wrapping_sub(later) & MASK
}

/// Instructions per SysTick count, from a loop of 2 000 000 instructions (`subs`, `bne`); 0
/// when SysTick does not advance (no instruction counting).
pub fn instructions_per_count() -> u64 {
    const LOOPS: u32 = 1_000_000;
    let start = now();
    // SAFETY: a register-only countdown loop.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, #1",
            "bne 2b",
            n = inout(reg) LOOPS => _,
            options(nomem, nostack)
        );
    }
    let counts = u64::from(elapsed(start, now()));
    if counts == 0 {
        return 0;
    }
    (2 * u64::from(LOOPS) + counts / 2) / counts
}
