//! Helpers shared by the end-to-end tests.

use std::path::PathBuf;

/// A scratch MCAP file under the target directory, removed on drop.
pub struct Scratch(pub PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `<prefix><name>-<pid>.mcap` under the target directory (the pid keeps parallel test
/// binaries apart).
pub fn scratch(prefix: &str, name: &str) -> Scratch {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let _ = std::fs::create_dir_all(&dir);
    Scratch(dir.join(format!("{prefix}{name}-{}.mcap", std::process::id())))
}
