//! The flight software on the emulated Cortex-M7: the firmware (`bins/fsw-firmware`, its own
//! workspace, built for `thumbv7em-none-eabihf` with `-C target-cpu=cortex-m7`) booted on
//! QEMU's `mps2-an500`, talking over semihosting file I/O on two FIFOs in a scratch directory
//! (`fsw.in` to the board, `fsw.out` from it), and the run's link key in `fsw.key` (mode 600,
//! removed once the board has started; the space link's in `sdls.key` likewise). QEMU runs with `-icount shift=0`: the board's
//! virtual time is its instruction count, which the firmware reads back as its cost per tick.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Stdio};
use std::sync::mpsc;
use std::time::Duration as WallDuration;

use fsw::node::{FlightConfig, LinkKey};

use crate::link::{
    FlightComputer, LinkError, Linked, Owned, Placement, ScratchDir, Stream, WithScratch,
    fresh_key, write_key_file,
};

/// The QEMU machine: an MPS2 board with the AN500 image, a Cortex-M7 with a double-precision
/// FPU.
pub const MACHINE: &str = "mps2-an500";

/// The firmware package's directory in this source tree.
pub fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bins/fsw-firmware")
}

/// `qemu-system-arm` on the `PATH`, if there is one.
pub fn find_qemu() -> Option<PathBuf> {
    let name = format!("qemu-system-arm{}", std::env::consts::EXE_SUFFIX);
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(&name))
            .find(|p| p.is_file())
    })
}

/// Builds the firmware (a no-op when it is up to date) and returns its ELF image.
pub fn build_firmware() -> Result<PathBuf, String> {
    build_image(false)
}

/// Builds the firmware image with the space link's end on board (`fsw-firmware-space-link`,
/// `--features space-link`: SDLS, FARM-1 and TM framing for a run that flies frames) and
/// returns its ELF image. It also flies bare packets.
pub fn build_firmware_space_link() -> Result<PathBuf, String> {
    build_image(true)
}

fn build_image(space_link: bool) -> Result<PathBuf, String> {
    let dir = firmware_dir();
    if !dir.join("Cargo.toml").is_file() {
        return Err(format!(
            "the firmware's sources are not at {} (this fsw-sim was built from another tree)",
            dir.display()
        ));
    }
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Process::new(cargo)
        .args([
            "build",
            "--release",
            "--locked",
            // The flight computer's image alone: the crate has other binaries (the spatial
            // step's count), and the artifact read below must be this one.
            "--bin",
            if space_link {
                "fsw-firmware-space-link"
            } else {
                "fsw-firmware"
            },
            "--features",
            if space_link { "space-link" } else { "" },
            "--message-format=json-render-diagnostics",
        ])
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("cannot run cargo to build the firmware: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "the firmware did not build (cargo: {}); it needs `rustup target add \
             thumbv7em-none-eabihf`",
            out.status
        ));
    }
    // The one compiler artifact with an executable is the firmware's ELF (`--bin` above).
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .filter(|l| l.contains("\"reason\":\"compiler-artifact\""))
        .find_map(|l| {
            let at = l.find("\"executable\":\"")? + "\"executable\":\"".len();
            let end = l[at..].find('"')?;
            Some(PathBuf::from(&l[at..at + end]))
        })
        .ok_or_else(|| "cargo built the firmware but named no executable".to_string())
}

/// The placement `--fsw qemu` asks for: QEMU found, the firmware built (the image with the
/// space link on board, which flies bare packets and frames alike).
pub fn placement(firmware: Option<PathBuf>) -> Result<Placement, String> {
    let qemu = find_qemu().ok_or(
        "--fsw qemu: qemu-system-arm is not on the PATH (Debian: apt-get install qemu-system-arm)",
    )?;
    let firmware = match firmware {
        Some(f) => f,
        None => build_firmware_space_link().map_err(|e| format!("--fsw qemu: {e}"))?,
    };
    Ok(Placement::Qemu { qemu, firmware })
}

fn mkfifo(p: &Path) -> Result<(), LinkError> {
    let ok = Process::new("mkfifo")
        .arg(p)
        .status()
        .map_err(|e| LinkError::Io(format!("cannot run mkfifo for {}", p.display()), e))?;
    if ok.success() {
        Ok(())
    } else {
        Err(LinkError::Start(format!(
            "mkfifo {} failed ({ok})",
            p.display()
        )))
    }
}

/// Boots `firmware` under `qemu` and configures it with `config`.
pub fn start(
    qemu: &Path,
    firmware: &Path,
    config: &FlightConfig,
    space: Option<&crate::link::SpaceKey>,
) -> Result<Box<dyn FlightComputer>, LinkError> {
    let dir = ScratchDir::new("qemu")?;
    let (to_board, from_board) = (dir.0.join("fsw.in"), dir.0.join("fsw.out"));
    mkfifo(&to_board)?;
    mkfifo(&from_board)?;
    // The run's key, out of band: a file only this user can read, in this side's own
    // directory, read by the firmware before it opens its link.
    let key = fresh_key()?;
    let key_file = dir.0.join("fsw.key");
    write_key_file(&key_file, &key)?;
    // The space link's, the same way (`sdls.key`); without it the board flies bare packets.
    let sdls_file = dir.0.join("sdls.key");
    if let Some(k) = space {
        write_private(&sdls_file, &k.text())?;
    }
    // The board's console (semihosting) goes to our standard error.
    let console = std::io::stderr()
        .lock()
        .as_fd_clone()
        .map_err(|e| LinkError::Io("cannot share standard error".into(), e))?;
    let child = Process::new(qemu)
        .args(["-machine", MACHINE, "-cpu", "cortex-m7"])
        .args(["-display", "none", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0"])
        .arg("-kernel")
        .arg(firmware)
        .current_dir(&dir.0)
        .stdin(Stdio::null())
        .stdout(console)
        .spawn()
        .map_err(|e| LinkError::Io(format!("cannot start {}", qemu.display()), e))?;
    let mut board = Owned::new(child, "emulated board (QEMU)");
    // Opening a FIFO blocks until the other end opens it: in a thread, so that a board that
    // never comes up is noticed.
    let (tx, rx) = mpsc::channel();
    {
        let (to_board, from_board) = (to_board.clone(), from_board.clone());
        std::thread::spawn(move || {
            let w = OpenOptions::new().write(true).open(&to_board);
            let r = w.and_then(|w| File::open(&from_board).map(|r| (r, w)));
            let _ = tx.send(r);
        });
    }
    let deadline = std::time::Instant::now() + crate::link::ANSWER_TIMEOUT;
    let (r, w) = loop {
        match rx.recv_timeout(WallDuration::from_millis(20)) {
            Ok(files) => {
                break files.map_err(|e| LinkError::Io("cannot open the FIFOs".into(), e))?;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if board.exited() || std::time::Instant::now() > deadline {
                    // Unblock the opener thread before giving up: open the ends it waits on.
                    let _ = OpenOptions::new().read(true).write(true).open(&to_board);
                    let _ = OpenOptions::new().read(true).write(true).open(&from_board);
                    board.end(WallDuration::ZERO);
                    return Err(LinkError::Start(
                        "the emulated board did not open its link (QEMU ended or hung)".into(),
                    ));
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(LinkError::Start("the FIFO opener ended".into()));
            }
        }
    };
    let what = format!(
        "QEMU {MACHINE} (Cortex-M7, pid {}) over semihosting FIFOs",
        board.pid()
    );
    let inner = Linked::start(
        Stream::new(r, w),
        LinkKey::new(&key),
        config,
        what,
        Some(board),
    );
    let _ = std::fs::remove_file(&key_file);
    let _ = std::fs::remove_file(&sdls_file);
    let inner = inner?;
    // The flight computer behind the FIFOs, with the directory that holds them.
    Ok(Box::new(WithScratch {
        inner,
        _dir: Some(dir),
    }))
}

/// Shares a standard stream as a child's.
trait AsFdClone {
    fn as_fd_clone(&self) -> std::io::Result<Stdio>;
}

#[cfg(unix)]
impl AsFdClone for std::io::StderrLock<'_> {
    fn as_fd_clone(&self) -> std::io::Result<Stdio> {
        use std::os::fd::AsFd;
        Ok(Stdio::from(self.as_fd().try_clone_to_owned()?))
    }
}

/// Writes `text` to a new file `path` that only this user can read (mode 600).
fn write_private(path: &Path, text: &str) -> Result<(), LinkError> {
    use std::io::Write;
    let mut o = OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    o.open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| LinkError::Io(format!("cannot write the key file {}", path.display()), e))
}
