//! What a log holds when the process dies before finishing it.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{read_file, scratch_dir, to_read_message};
use tools::{Logger, LoggerOptions, TelemetrySpec, ns_from_secs};

/// Set in the child process to the log path it writes.
const CHILD_ENV: &str = "FREEFLYER_TOOLS_KILL_CHILD";
/// Samples at 100 Hz over 0..=3 s: closed into chunks by `flush` before the kill.
const FLUSHED: usize = 301;
/// Samples after the flush, in a chunk that is still open at the kill.
const UNFLUSHED: usize = 40;

/// Logs `FLUSHED` samples and flushes, then `UNFLUSHED` more into the open chunk.
fn write_partial(logger: &Logger) {
    let channel = logger
        .register_telemetry(
            TelemetrySpec::new("/telemetry/base", "freeflyer.BaseTelemetry")
                .scalar("x", "m", "base x"),
        )
        .expect("register");
    for k in 0..FLUSHED {
        let t = ns_from_secs(k as f64 * 0.01);
        logger.log_telemetry(t, &channel, &[k as f64]).expect("log");
    }
    logger.flush().expect("flush");
    for k in FLUSHED..FLUSHED + UNFLUSHED {
        let t = ns_from_secs(k as f64 * 0.01);
        logger.log_telemetry(t, &channel, &[k as f64]).expect("log");
    }
}

/// Reads a file linearly the way a streaming reader does; returns the `x` of every message
/// read before the first error, and the error that ended the stream, if one did.
fn read_linearly(bytes: &[u8]) -> (Vec<f64>, Option<String>) {
    let mut xs = Vec::new();
    let stream = mcap::MessageStream::new(bytes).expect("start magic and header intact");
    for m in stream {
        match m {
            Ok(m) => xs.push(to_read_message(m).json["x"].as_f64().expect("x")),
            Err(e) => return (xs, Some(e.to_string())),
        }
    }
    (xs, None)
}

fn assert_flushed_prefix(bytes: &[u8]) {
    // No footer: the indexed reader finds no summary.
    assert!(
        !matches!(mcap::Summary::read(bytes), Ok(Some(_))),
        "a killed log has no summary"
    );
    let (xs, error) = read_linearly(bytes);
    // Every message of the closed chunks, in order, and nothing of the open one.
    let expected: Vec<f64> = (0..FLUSHED).map(|k| k as f64).collect();
    assert_eq!(xs, expected);
    let error = error.expect("the cut-off end is reported, not hidden");
    eprintln!("linear read of the cut file ends with: {error}");
}

#[test]
fn killed_process_leaves_readable_chunks() {
    if let Ok(path) = std::env::var(CHILD_ENV) {
        // Child: write, say so, and wait to be killed.
        let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
        write_partial(&logger);
        println!("written {}", logger.partial_path().display());
        // Wait for the kill; give up after a while so that a failed parent leaves no orphan.
        std::thread::sleep(Duration::from_secs(120));
        std::process::exit(1);
    }
    let dir = scratch_dir("kill");
    let path = dir.join("killed.mcap");
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "killed_process_leaves_readable_chunks",
            "--nocapture",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn child");
    let stdout = child.stdout.take().expect("child stdout");
    let partial = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .find_map(|l| l.strip_prefix("written ").map(std::path::PathBuf::from))
        .expect("child did not write");
    // Let the writer thread take the unflushed samples into its open chunk, then kill -9.
    std::thread::sleep(Duration::from_millis(300));
    child.kill().expect("kill child");
    child.wait().expect("reap child");
    // Nothing under the final name: only the partial file, with the closed chunks.
    assert!(!path.exists(), "a killed log never takes its final name");
    assert_eq!(
        tools::partial_target(&partial).as_deref(),
        Some(path.as_path())
    );
    let bytes = read_file(&partial);
    assert_flushed_prefix(&bytes);

    // Recovered: complete and indexed, every message of the closed chunks read by the
    // summary's chunk indexes.
    let recovered = dir.join("recovered.mcap");
    let kept = tools::recover(&partial, &recovered).expect("recover");
    assert_eq!(kept.messages, FLUSHED as u64);
    assert!(kept.cut.is_some(), "the cut-off end is reported");
    let bytes = read_file(&recovered);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a recovered file has its summary");
    let mut xs = Vec::new();
    for index in &summary.chunk_indexes {
        for m in summary.stream_chunk(&bytes, index).expect("chunk") {
            xs.push(
                to_read_message(m.expect("message")).json["x"]
                    .as_f64()
                    .expect("x"),
            );
        }
    }
    xs.sort_by(f64::total_cmp);
    let expected: Vec<f64> = (0..FLUSHED).map(|k| k as f64).collect();
    assert_eq!(xs, expected);
    assert_eq!(summary.stats.expect("stats").message_count, FLUSHED as u64);
    assert!(
        summary
            .metadata_indexes
            .iter()
            .any(|m| m.name == tools::RECOVERY_METADATA)
    );
}

#[test]
fn bytes_copied_before_finish_are_readable() {
    let dir = scratch_dir("copy");
    let path = dir.join("live.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    write_partial(&logger);
    std::thread::sleep(Duration::from_millis(300));
    // A copy taken while the logger still runs stands for a kill at that moment; the final
    // name has nothing yet.
    assert!(!path.exists());
    let partial = logger.partial_path().to_path_buf();
    assert_flushed_prefix(&read_file(&partial));
    logger.finish().expect("finish");
    let (xs, error) = read_linearly(&read_file(&path));
    assert_eq!(error, None);
    assert_eq!(xs.len(), FLUSHED + UNFLUSHED);
    assert!(Path::new(&path).exists());
    assert!(!partial.exists(), "renamed into place");
}

#[test]
fn recovering_a_finished_log_keeps_everything() {
    let dir = scratch_dir("recover-whole");
    let path = dir.join("whole.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    write_partial(&logger);
    logger
        .attach(0, "robot.toml", "application/toml", b"x = 1".to_vec())
        .expect("attach");
    logger.finish().expect("finish");
    let kept = tools::recover(&path, &path).expect("recover in place");
    assert_eq!(kept.messages, (FLUSHED + UNFLUSHED) as u64);
    assert_eq!(kept.cut, None);
    assert_eq!(kept.attachments, 1);
    let bytes = read_file(&path);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("present");
    assert_eq!(summary.attachment_indexes.len(), 1);
    assert_eq!(
        summary.stats.expect("stats").message_count,
        (FLUSHED + UNFLUSHED) as u64
    );
    let e = tools::recover(&dir.join("none.mcap"), &dir.join("out.mcap")).unwrap_err();
    assert!(e.to_string().contains("cannot read"), "{e}");
    std::fs::write(dir.join("text.mcap"), "not a log").expect("write");
    let e = tools::recover(&dir.join("text.mcap"), &dir.join("out.mcap")).unwrap_err();
    assert!(e.to_string().contains("not an MCAP file"), "{e}");
}
