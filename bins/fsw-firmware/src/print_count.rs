//! A count printed in decimal over semihosting, for the measuring binaries.

use crate::semihosting;

/// `n` in decimal followed by `tail`, NUL-terminated, into `buf`; the bytes used.
fn decimal(mut n: u64, tail: &[u8], buf: &mut [u8; 64]) -> usize {
    let mut digits = [0u8; 20];
    let mut k = 0;
    loop {
        digits[k] = b'0' + (n % 10) as u8;
        n /= 10;
        k += 1;
        if n == 0 {
            break;
        }
    }
    let mut at = 0;
    while k > 0 {
        k -= 1;
        buf[at] = digits[k];
        at += 1;
    }
    for &b in tail {
        buf[at] = b;
        at += 1;
    }
    buf[at] = 0;
    at + 1
}

/// Prints `label` then `n` in decimal and a newline.
pub fn print_count(label: &[u8], n: u64) {
    semihosting::print(label);
    let mut buf = [0u8; 64];
    decimal(n, b"\n", &mut buf);
    semihosting::print(&buf);
}
