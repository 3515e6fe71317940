//! The few ARM semihosting calls the firmware makes (`bkpt 0xAB`).

const SYS_OPEN: usize = 0x01;
const SYS_WRITE0: usize = 0x04;
const SYS_WRITE: usize = 0x05;
const SYS_READ: usize = 0x06;
const SYS_EXIT: usize = 0x18;
/// `ADP_Stopped_ApplicationExit`: QEMU exits with status 0.
const EXIT_OK: usize = 0x20026;
/// `ADP_Stopped_RunTimeErrorUnknown`: QEMU exits with status 1.
const EXIT_ERROR: usize = 0x20023;
/// fopen mode "rb".
pub const READ: usize = 1;
/// fopen mode "wb".
pub const WRITE: usize = 5;

fn call(op: usize, arg: usize) -> usize {
    let mut r0 = op;
    // SAFETY: the semihosting trap reads the block `arg` points to (valid for the call,
    // built by the callers below) and returns in r0; it touches no other guest state.
    unsafe {
        core::arch::asm!("bkpt #0xab", inout("r0") r0, in("r1") arg, options(nostack));
    }
    r0
}

/// Opens the host file `path` (NUL-terminated) in `mode`; its handle, `None` if refused.
pub fn open(path: &[u8], mode: usize) -> Option<usize> {
    let len = path.len().saturating_sub(1);
    let args = [path.as_ptr() as usize, mode, len];
    let h = call(SYS_OPEN, args.as_ptr() as usize);
    (h as isize >= 0).then_some(h)
}

/// Writes all of `bytes` to `handle`; `false` if the host wrote less.
pub fn write(handle: usize, bytes: &[u8]) -> bool {
    let args = [handle, bytes.as_ptr() as usize, bytes.len()];
    call(SYS_WRITE, args.as_ptr() as usize) == 0
}

/// Reads exactly `buf.len()` bytes from `handle`; `false` at end of file or on error.
pub fn read_exact(handle: usize, buf: &mut [u8]) -> bool {
    let mut at = 0;
    while at < buf.len() {
        let want = buf.len() - at;
        let args = [handle, buf[at..].as_mut_ptr() as usize, want];
        // The call returns the bytes it did not read; all of them means end of file.
        let left = call(SYS_READ, args.as_ptr() as usize);
        if left >= want {
            return false;
        }
        at += want - left;
    }
    true
}

/// Prints a NUL-terminated message on the host's console.
pub fn print(message: &[u8]) {
    call(SYS_WRITE0, message.as_ptr() as usize);
}

/// Ends the emulation: QEMU exits 0 when `ok`, 1 otherwise.
pub fn exit(ok: bool) -> ! {
    loop {
        call(SYS_EXIT, if ok { EXIT_OK } else { EXIT_ERROR });
    }
}
