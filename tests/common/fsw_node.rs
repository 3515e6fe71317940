//! The `fsw-node` executable for the tests that start a flight computer process.

use std::path::PathBuf;

/// The `fsw-node` executable, built once for this test binary: it is a package of its own
/// (the flight computer's process links no simulator crate), so cargo does not hand its path to
/// this package's tests; this asks cargo for it, in this test's profile and target directory,
/// and takes the path cargo reports.
///
/// It is asked as `cargo test` built it: the workspace's default members with this test
/// target, so that dev-dependencies count in the features as they did there. A plain `cargo
/// build -p fsw-node` resolves its dependencies' features without them, and compiled nalgebra,
/// `dynamics`, `fsw` and the rest a second time in the middle of CI's test run (about a minute
/// on two cores); this way what `cargo test` built is fresh, and only the binary is linked.
pub fn node() -> PathBuf {
    static NODE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    NODE.get_or_init(|| {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut build = std::process::Command::new(cargo);
        build
            .args(["build", "--locked", "--bin", "fsw-node", "--test"])
            .arg(env!("CARGO_CRATE_NAME"))
            .arg("--message-format=json-render-diagnostics")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(std::process::Stdio::null());
        if !cfg!(debug_assertions) {
            build.arg("--release");
        }
        let out = build.output().expect("cargo runs");
        assert!(
            out.status.success(),
            "cargo build -p fsw-node failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| l.contains("\"compiler-artifact\"") && l.contains("\"fsw-node\""))
            .find_map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).ok()?;
                v["executable"].as_str().map(PathBuf::from)
            })
            .expect("cargo names the fsw-node executable it built")
    })
    .clone()
}

/// The address a started `fsw-node --listen …` serves on, read from its first line of output.
pub fn listening_at(node: &mut std::process::Child) -> String {
    use std::io::BufRead;
    let mut line = String::new();
    std::io::BufReader::new(node.stdout.take().expect("fsw-node's stdout piped"))
        .read_line(&mut line)
        .expect("fsw-node's first line");
    line.trim()
        .strip_prefix(freeflyer::link::LISTENING)
        .unwrap_or_else(|| panic!("{line:?}"))
        .to_string()
}
