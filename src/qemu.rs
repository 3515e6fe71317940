//! The flight software on the emulated Cortex-M7.

use crate::link::Placement;

/// The placement for `--fsw qemu`.
pub fn placement() -> Result<Placement, String> {
    Err("--fsw qemu: the firmware is not part of this build yet".into())
}
