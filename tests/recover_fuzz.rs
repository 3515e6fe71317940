//! `recover` over damaged logs: a real run's log, its bytes flipped, cut and its length fields
//! overwritten, recovered a few hundred times. No case may crash (an allocation abort would end
//! this process), every output must read back whole through the `mcap` crate's own readers
//! (its indexed summary and its message stream, not the code that wrote it), and a chunk
//! damaged in the middle of the file is skipped while the chunks after it are kept.

mod common;

use std::path::Path;

use freeflyer::logging::RunLog;
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;

/// Flies `station-keep` for `duration` s with its log at `path`.
fn fly_logged(duration: f64, path: &Path) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let log = RunLog::create(path, &file, &spec, plant::ROBOT_TOML, 3, true).unwrap();
    let mut run = Run::new(
        file,
        &spec,
        &RunOptions {
            seed: 3,
            duration: Some(duration),
        },
    )
    .unwrap();
    run.attach_log(log);
    run.run_to_end();
    let report = run.report(false);
    let log = run.take_log().unwrap();
    log.verdict(&report);
    log.finish().unwrap();
}

/// SplitMix64, for reproducible damage.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Where each chunk's compressed records lie in `bytes`, walking the file's records by their
/// framing (MCAP: opcode, u64 length, body; a chunk's body: three u64, a u32 CRC, the
/// compression's name, the records' u64 length, the records).
fn chunk_spans(bytes: &[u8]) -> Vec<std::ops::Range<usize>> {
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()) as usize;
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
    let mut spans = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let (opcode, len) = (bytes[at], u64_at(at + 1));
        let body = at + 9;
        if opcode == mcap::records::op::CHUNK {
            let name = u32_at(body + 28);
            let records = body + 32 + name + 8;
            spans.push(records..records + u64_at(body + 32 + name));
        }
        if opcode == mcap::records::op::DATA_END {
            break;
        }
        at = body + len;
    }
    spans
}

/// Reads `path` back as an indexed reader and a streaming one would: its summary, and every
/// message in order; returns the messages, or why the file is not whole.
fn read_back(path: &Path) -> Result<u64, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| format!("summary: {e}"))?
        .ok_or("no summary")?;
    let mut n = 0u64;
    for m in mcap::MessageStream::new(&bytes).map_err(|e| format!("stream: {e}"))? {
        m.map_err(|e| format!("message {n}: {e}"))?;
        n += 1;
    }
    let counted = summary.stats.map(|s| s.message_count).unwrap_or(0);
    if counted != n {
        return Err(format!("statistics say {counted} messages, {n} read"));
    }
    Ok(n)
}

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    recovered: usize,
    refused: usize,
    chunks_skipped: u64,
}

#[test]
fn recover_survives_flips_cuts_and_header_edits() {
    let log = common::scratch("recover-fuzz-", "log");
    fly_logged(6.0, &log.0);
    let clean = std::fs::read(&log.0).unwrap();
    let spans = chunk_spans(&clean);
    assert!(spans.len() >= 3, "the log has {} chunks", spans.len());
    println!("log of {} bytes, {} chunks", clean.len(), spans.len());
    let whole = read_back(&log.0).unwrap();
    let input = common::scratch("recover-fuzz-", "damaged");
    let output = common::scratch("recover-fuzz-", "out");
    let mut rng = Rng(28);
    let mut tally = Tally::default();
    let mut failures = Vec::new();
    let mut try_case = |what: String, bytes: &[u8], tally: &mut Tally| {
        std::fs::write(&input.0, bytes).unwrap();
        let _ = std::fs::remove_file(&output.0);
        tally.cases += 1;
        match tools::recover(&input.0, &output.0) {
            Ok(kept) => {
                tally.recovered += 1;
                tally.chunks_skipped += kept.damaged_chunks;
                match read_back(&output.0) {
                    // The recovery's own metadata record is no message.
                    Ok(n) if n == kept.messages => {}
                    Ok(n) => failures.push(format!("{what}: {n} read, {} said", kept.messages)),
                    Err(e) => failures.push(format!("{what}: output unreadable: {e}")),
                }
            }
            Err(tools::RecoverError::Write { .. }) => {
                failures.push(format!("{what}: a write failed"));
            }
            Err(_) => tally.refused += 1,
        }
    };
    // One bit flipped inside a chunk's compressed records (what made the mcap reader allocate
    // 10^18 bytes), anywhere in the file, ten at once.
    for i in 0..150 {
        let span = &spans[rng.below(spans.len())];
        let at = span.start + rng.below(span.len());
        let mut b = clean.clone();
        b[at] ^= 1 << rng.below(8);
        try_case(format!("chunk flip {i} at {at}"), &b, &mut tally);
    }
    for i in 0..60 {
        let at = rng.below(clean.len());
        let mut b = clean.clone();
        b[at] ^= 1 << rng.below(8);
        try_case(format!("flip {i} at {at}"), &b, &mut tally);
    }
    for i in 0..20 {
        let mut b = clean.clone();
        for _ in 0..10 {
            let at = rng.below(b.len());
            b[at] ^= 1 << rng.below(8);
        }
        try_case(format!("ten flips {i}"), &b, &mut tally);
    }
    // Cut anywhere (a kill, a full disk).
    for i in 0..60 {
        let at = rng.below(clean.len());
        try_case(format!("cut {i} at {at}"), &clean[..at], &mut tally);
    }
    // A length or size field overwritten: 8 bytes at a random place (a record's length, a
    // chunk's declared sizes) set to a huge or a random value.
    for i in 0..60 {
        let at = rng.below(clean.len() - 8);
        let v: u64 = if i % 2 == 0 {
            1_000_000_000_000_000_000
        } else {
            rng.next()
        };
        let mut b = clean.clone();
        b[at..at + 8].copy_from_slice(&v.to_le_bytes());
        try_case(format!("edit {i} at {at}"), &b, &mut tally);
    }
    println!(
        "recover fuzz: {} cases, {} recovered ({} damaged chunks skipped in all), {} refused \
         with a reason, 0 crashes, {} outputs unreadable",
        tally.cases,
        tally.recovered,
        tally.chunks_skipped,
        tally.refused,
        failures.len()
    );
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(tally.chunks_skipped > 0, "{tally:?}");

    // A flipped byte in the middle chunk: it alone is lost, the chunks after it are kept.
    let mid = &spans[spans.len() / 2];
    let mut b = clean.clone();
    b[mid.start + mid.len() / 2] ^= 0x10;
    std::fs::write(&input.0, &b).unwrap();
    let kept = tools::recover(&input.0, &output.0).unwrap();
    assert_eq!(kept.damaged_chunks, 1, "{kept:?}");
    assert!(kept.damage.is_some());
    let n = read_back(&output.0).unwrap();
    assert!(
        n < whole && n > whole * (spans.len() as u64 - 2) / spans.len() as u64,
        "{n} of {whole} messages kept, one chunk of {} lost",
        spans.len()
    );
}

#[test]
fn recover_refuses_what_is_not_a_regular_file() {
    let out = common::scratch("recover-fuzz-", "dev-out");
    let e = tools::recover(Path::new("/dev/zero"), &out.0).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = tools::recover(Path::new(env!("CARGO_TARGET_TMPDIR")), &out.0).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
}
