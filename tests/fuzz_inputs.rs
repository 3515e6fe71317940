//! Input fuzzing: seeded mutants of every shipped scenario and of the robot file, each written
//! to a file and given to [`Inputs::load`] (what `fsw-sim` calls with `--scenario PATH` or
//! `--robot PATH`), then flown for a fraction of a second when it loads. Every mutant must end
//! in one of two ways, with no panic, no abort and no hang:
//!
//! - an error (exit 2 in the binary) whose message names a file of the run and a field that
//!   exists there: resolved in the file as mutated, or a key the mutant removed (resolved in the
//!   file it came from). A message names no field only when the file as a whole is at fault:
//!   unreadable, too large, not UTF-8 or not TOML;
//! - a run: built, flown, judged.
//!
//! One mutant in [`BINARY_EVERY`] is also given to the `fsw-sim` binary itself, which must exit
//! 2 with the same message or fly (0 or 1), and never be killed by a signal.
//!
//! The mutations: keys deleted, values of the wrong type, NaN, ±∞, ±1e300, negated and zeroed
//! numbers (bare or in a quantity such as `"5 mm"`), array entries added and removed, unknown and
//! duplicate keys, nesting past the TOML reader's limit, bytes that are not UTF-8, files near and
//! past the size limit, and combinations. The same seed gives the same mutants; another one
//! (`FREEFLYER_FUZZ_SEED=n`) and more of them (`FREEFLYER_FUZZ_MUTANTS=n` per file) explore
//! further. A mutant that fails is printed with its seed and left on disk under
//! `target/tmp/fuzz-inputs-<pid>/`; after an abort (which ends the test process) the last mutant
//! of each worker is there too.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use freeflyer::inputs::{BUILTIN_ROBOT, Inputs};
use freeflyer::run::{RunError, RunOptions};
use freeflyer::scenario::BUILTIN;
use toml::Value;

/// Mutants of each file (12 scenarios and the robot file) per run.
const MUTANTS_PER_FILE: usize = 170;
/// The seed of the default run.
const SEED: u64 = 0x00f1_7e55_2024;
/// Simulated seconds flown by a mutant that loads (`--duration` of the binary's runs): past the
/// shipped timelines' first commands (Idle at 0.2 s, the station point and a mode at 0.5 s, Capture
/// or a gripper at 1.0 s).
const FLY: f64 = 1.2;
/// Wall time after which a mutant counts as hung.
const HANG: Duration = Duration::from_secs(60);
/// Every this many mutants, one goes through the binary too.
const BINARY_EVERY: usize = 25;

// ---------------------------------------------------------------------------------------------
// A small seeded generator (SplitMix64): deterministic, no dependency.

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        ((self.next() >> 11) as f64) < p * (1u64 << 53) as f64
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

// ---------------------------------------------------------------------------------------------
// Paths into a TOML document, written as the error messages write them: `a.b[2].c`.

#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn show(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// `a.b[2].c` as segments; `None` if it is not such a path (an empty part, a bad index).
fn parse_path(path: &str) -> Option<Vec<Seg>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if key.is_empty() {
            return None;
        }
        out.push(Seg::Key(key.to_string()));
        let mut rest = rest;
        while !rest.is_empty() {
            let inner = rest.strip_prefix('[')?;
            let close = inner.find(']')?;
            out.push(Seg::Index(inner[..close].parse().ok()?));
            rest = &inner[close + 1..];
        }
    }
    Some(out)
}

fn resolve<'a>(doc: &'a Value, path: &[Seg]) -> Option<&'a Value> {
    let mut cur = doc;
    for seg in path {
        cur = match (seg, cur) {
            (Seg::Key(k), Value::Table(t)) => t.get(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn resolve_mut<'a>(doc: &'a mut Value, path: &[Seg]) -> Option<&'a mut Value> {
    let mut cur = doc;
    for seg in path {
        cur = match (seg, cur) {
            (Seg::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Every node below the root, with its path.
fn nodes(v: &Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                path.push(Seg::Key(k.clone()));
                out.push(path.clone());
                nodes(v, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                out.push(path.clone());
                nodes(v, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

/// A quantity written with its unit, `"5 mm"`: (the number, the rest).
fn quantity(s: &str) -> Option<(f64, &str)> {
    let (num, unit) = s.trim().split_once(' ')?;
    Some((num.parse().ok()?, unit))
}

fn is_numeric(v: &Value) -> bool {
    match v {
        Value::Integer(_) | Value::Float(_) => true,
        Value::String(s) => quantity(s).is_some(),
        _ => false,
    }
}

// ---------------------------------------------------------------------------------------------
// Mutations.

/// What a mutant was made by, for the counts: each of the kinds of bad input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Op {
    DeleteKey,
    WrongType,
    NaN,
    Infinity,
    Huge,
    Negative,
    Zero,
    ExtraEntry,
    MissingEntry,
    UnknownKey,
    DuplicateKey,
    DeepNesting,
    InvalidUtf8,
    LargeFile,
}

const OPS: [Op; 14] = [
    Op::DeleteKey,
    Op::WrongType,
    Op::NaN,
    Op::Infinity,
    Op::Huge,
    Op::Negative,
    Op::Zero,
    Op::ExtraEntry,
    Op::MissingEntry,
    Op::UnknownKey,
    Op::DuplicateKey,
    Op::DeepNesting,
    Op::InvalidUtf8,
    Op::LargeFile,
];

/// A numeric value (bare, or the number of a quantity) replaced by `f(x)`, keeping its unit.
fn renumber(v: &Value, f: impl Fn(f64) -> f64, as_int: Option<i64>) -> Value {
    match v {
        Value::String(s) => {
            let (x, unit) = quantity(s).expect("a quantity");
            // As a user would write it: `nan`, `inf`, `-inf`, `1e300`.
            let y = f(x);
            let n = if y.is_nan() {
                "nan".to_string()
            } else if y.is_infinite() {
                if y > 0.0 { "inf" } else { "-inf" }.to_string()
            } else {
                format!("{y:e}")
            };
            Value::String(format!("{n} {unit}"))
        }
        Value::Integer(i) => match as_int {
            Some(n) => Value::Integer(n),
            None => Value::Float(f(*i as f64)),
        },
        Value::Float(x) => Value::Float(f(*x)),
        _ => unreachable!("not numeric"),
    }
}

fn wrong_type(v: &Value, rng: &mut Rng) -> Value {
    let candidates = [
        Value::String("seven".into()),
        Value::String(String::new()),
        Value::String("5 parsecs".into()),
        Value::String("\u{0}".into()),
        Value::String("x".repeat(300)),
        Value::Integer(7),
        Value::Float(2.5),
        Value::Boolean(true),
        Value::Array(Vec::new()),
        Value::Array(vec![Value::Integer(1), Value::String("a".into())]),
        Value::Table(toml::Table::new()),
        Value::Datetime("1989-05-15T12:00:00Z".parse().expect("a datetime")),
    ];
    loop {
        let c = rng.pick(&candidates);
        if std::mem::discriminant(c) != std::mem::discriminant(v) {
            return c.clone();
        }
    }
}

/// One structured mutation of `doc` by `op`, or `None` if the document has nothing it applies to.
fn mutate(doc: &mut Value, op: Op, rng: &mut Rng) -> Option<String> {
    let mut all = Vec::new();
    nodes(doc, &mut Vec::new(), &mut all);
    let numeric: Vec<_> = all
        .iter()
        .filter(|p| resolve(doc, p).is_some_and(is_numeric))
        .cloned()
        .collect();
    let arrays: Vec<_> = all
        .iter()
        .filter(|p| matches!(resolve(doc, p), Some(Value::Array(_))))
        .cloned()
        .collect();
    let mut tables: Vec<Vec<Seg>> = all
        .iter()
        .filter(|p| matches!(resolve(doc, p), Some(Value::Table(_))))
        .cloned()
        .collect();
    tables.push(Vec::new());
    let set_numeric = |doc: &mut Value, rng: &mut Rng, f: &dyn Fn(f64) -> f64, int: Option<i64>| {
        let path = rng.pick(&numeric).clone();
        let node = resolve_mut(doc, &path).expect("a node");
        *node = renumber(node, f, int);
        Some(format!("{} = {}", show(&path), node))
    };
    if numeric.is_empty()
        && matches!(
            op,
            Op::NaN | Op::Infinity | Op::Huge | Op::Negative | Op::Zero
        )
    {
        return None;
    }
    match op {
        Op::DeleteKey => {
            let path = rng.pick(&all).clone();
            let (last, parent) = path.split_last()?;
            match (resolve_mut(doc, parent)?, last) {
                (Value::Table(t), Seg::Key(k)) => {
                    t.remove(k);
                }
                (Value::Array(a), Seg::Index(i)) => {
                    a.remove(*i);
                }
                _ => return None,
            }
            Some(format!("deleted {}", show(&path)))
        }
        Op::WrongType => {
            let path = rng.pick(&all).clone();
            let node = resolve_mut(doc, &path)?;
            *node = wrong_type(node, rng);
            Some(format!("{} = {}", show(&path), node))
        }
        Op::NaN => set_numeric(doc, rng, &|_| f64::NAN, None),
        Op::Infinity => {
            let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
            set_numeric(doc, rng, &move |_| sign * f64::INFINITY, None)
        }
        Op::Huge => {
            let (x, int) = *rng.pick(&[
                (1e300, None),
                (-1e300, None),
                (1e18, Some(i64::MAX)),
                (-1e18, Some(i64::MIN)),
                (4e9, Some(1 << 32)),
            ]);
            set_numeric(doc, rng, &move |_| x, int)
        }
        Op::Negative => {
            let path = rng.pick(&numeric).clone();
            let node = resolve_mut(doc, &path).expect("a node");
            let neg = match &*node {
                Value::Integer(i) => Value::Integer(if *i == 0 { -1 } else { -i }),
                other => renumber(other, |x| if x == 0.0 { -1.0 } else { -x }, None),
            };
            *node = neg;
            Some(format!("{} = {}", show(&path), node))
        }
        Op::Zero => {
            let zero = if rng.chance(0.2) { -0.0 } else { 0.0 };
            set_numeric(doc, rng, &move |_| zero, Some(0))
        }
        Op::ExtraEntry => {
            let path = rng.pick(&arrays).clone();
            let Some(Value::Array(a)) = resolve_mut(doc, &path) else {
                return None;
            };
            let extra = match a.first() {
                Some(first) if rng.chance(0.6) => first.clone(),
                _ => rng
                    .pick(&[
                        Value::Float(0.5),
                        Value::Integer(3),
                        Value::String("x".into()),
                    ])
                    .clone(),
            };
            a.push(extra);
            Some(format!("{}[{}] added", show(&path), a.len() - 1))
        }
        Op::MissingEntry => {
            let path = rng.pick(&arrays).clone();
            let Some(Value::Array(a)) = resolve_mut(doc, &path) else {
                return None;
            };
            if a.is_empty() {
                return None;
            }
            let i = if rng.chance(0.5) {
                a.len() - 1
            } else {
                rng.below(a.len())
            };
            a.remove(i);
            Some(format!("{}[{i}] removed", show(&path)))
        }
        Op::UnknownKey => {
            let path = rng.pick(&tables).clone();
            let Some(Value::Table(t)) = resolve_mut(doc, &path) else {
                return None;
            };
            // A stranger, or a near miss of a key that is there (a typo).
            let key = match t.keys().nth(rng.below(t.len().max(1))) {
                Some(k) if rng.chance(0.5) => format!("{k}s"),
                _ => rng
                    .pick(&["bogus", "extra_key", "Mass", "units"])
                    .to_string(),
            };
            if t.contains_key(&key) {
                return None;
            }
            t.insert(key.clone(), Value::Float(1.0));
            let mut p = path.clone();
            p.push(Seg::Key(key));
            Some(format!("{} added", show(&p)))
        }
        Op::DuplicateKey | Op::DeepNesting | Op::InvalidUtf8 | Op::LargeFile => None,
    }
}

/// The lines of `text` that set a key (`key = value` on one line), with their offsets.
fn key_lines(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim();
        if !t.starts_with('[') && !t.starts_with('#') && t.contains(" = ") {
            out.push((at, line));
        }
        at += line.len();
    }
    out
}

/// One textual mutation of `text` by `op` (the ones a document cannot hold).
fn mutate_text(text: &str, op: Op, rng: &mut Rng) -> Option<(Vec<u8>, String)> {
    let lines = key_lines(text);
    match op {
        Op::DuplicateKey => {
            if rng.chance(0.2) {
                // A table header given twice.
                let headers: Vec<&str> = text
                    .lines()
                    .filter(|l| l.starts_with('[') && !l.starts_with("[["))
                    .collect();
                if let Some(h) = headers.get(rng.below(headers.len().max(1))) {
                    return Some((
                        format!("{text}\n{h}\n").into_bytes(),
                        format!("header {h} twice"),
                    ));
                }
            }
            let (at, line) = *rng.pick(&lines);
            let mut out = text.to_string();
            out.insert_str(at + line.len(), line);
            Some((out.into_bytes(), format!("`{}` twice", line.trim())))
        }
        Op::DeepNesting => {
            let (at, line) = *rng.pick(&lines);
            let key = line.split(" = ").next().expect("a key line");
            let depth = *rng.pick(&[30, 200, 1_000, 100_000]);
            let value = if rng.chance(0.5) {
                format!("{}1{}", "[".repeat(depth), "]".repeat(depth))
            } else {
                format!("{}1{}", "{ a = ".repeat(depth), " }".repeat(depth))
            };
            let mut out = text.to_string();
            out.replace_range(at..at + line.len(), &format!("{key} = {value}\n"));
            Some((
                out.into_bytes(),
                format!("{} nested {depth} deep", key.trim()),
            ))
        }
        Op::InvalidUtf8 => {
            const BAD: [&[u8]; 6] = [
                &[0xff],
                &[0xc3],
                &[0x80],
                &[0xc0, 0xaf],
                &[0xed, 0xa0, 0x80],
                &[0xf8, 0x88, 0x80, 0x80, 0x80],
            ];
            let bad = *rng.pick(&BAD);
            // Anywhere: in a key, a value, a string, a comment.
            let mut at = rng.below(text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            let mut out = text.as_bytes().to_vec();
            out.splice(at..at, bad.iter().copied());
            Some((out, format!("bytes {bad:02x?} at {at}")))
        }
        Op::LargeFile => {
            let limit = plant::spec::MAX_FILE_BYTES as usize;
            let (out, what) = match rng.below(4) {
                // Past the limit: refused before it is parsed.
                0 => {
                    let pad = limit + 1 + rng.below(4096) - text.len().min(limit);
                    (
                        format!("{text}\n#{}\n", "x".repeat(pad)),
                        "past the size limit",
                    )
                }
                // Just under it, in a comment: parses as the original.
                1 => {
                    let pad = limit - text.len() - 64 - rng.below(1 << 16);
                    (format!("{text}\n#{}\n", "y".repeat(pad)), "a long comment")
                }
                // A huge string value where one is.
                2 => {
                    let strings: Vec<_> =
                        lines.iter().filter(|(_, l)| l.contains(" = \"")).collect();
                    let (at, line) = **strings.get(rng.below(strings.len().max(1)))?;
                    let key = line.split(" = ").next().expect("a key line");
                    let mut out = text.to_string();
                    let s = "z".repeat(limit / 2);
                    out.replace_range(at..at + line.len(), &format!("{key} = \"{s}\"\n"));
                    (out, "a long string")
                }
                // Thousands of unknown keys.
                _ => {
                    let mut out = String::new();
                    for i in 0..20_000 {
                        out.push_str(&format!("k{i} = {i}\n"));
                    }
                    out.push_str(text);
                    (out, "20 000 keys")
                }
            };
            let n = out.len();
            Some((out.into_bytes(), format!("{what}: {n} bytes")))
        }
        _ => None,
    }
}

/// A mutant: its bytes, what made it, and the documents its structured mutations made one after
/// the other (the last is the one its textual mutation, if any, was applied to): a field an
/// error names may be one of them that a later mutation removed.
struct Mutant {
    bytes: Vec<u8>,
    ops: Vec<Op>,
    what: Vec<String>,
    docs: Vec<Value>,
}

fn make_mutant(original: &Value, text: &str, rng: &mut Rng) -> Mutant {
    let mut doc = original.clone();
    let mut ops = Vec::new();
    let mut what = Vec::new();
    let mut docs = Vec::new();
    // Mostly one mutation, sometimes two to four of the structured kinds.
    let n = if rng.chance(0.75) {
        1
    } else {
        2 + rng.below(3)
    };
    let textual = |op: Op| {
        matches!(
            op,
            Op::DuplicateKey | Op::DeepNesting | Op::InvalidUtf8 | Op::LargeFile
        )
    };
    let mut text_op = None;
    // Until something applies (a mutation can find nothing to act on: no array, no number).
    for k in 0.. {
        if k >= n && (!ops.is_empty() || text_op.is_some()) {
            break;
        }
        // Large files cost the most: one mutant in about forty.
        let op = loop {
            let op = *rng.pick(&OPS);
            if op != Op::LargeFile || rng.chance(0.3) {
                break op;
            }
        };
        if textual(op) {
            if text_op.is_none() || k + 1 == n {
                text_op = Some(op);
            }
            continue;
        }
        if let Some(w) = mutate(&mut doc, op, rng) {
            ops.push(op);
            what.push(w);
            docs.push(doc.clone());
        }
    }
    let mut bytes = if ops.is_empty() {
        text.as_bytes().to_vec()
    } else {
        toml::to_string(&doc)
            .expect("a document serialises")
            .into_bytes()
    };
    if let Some(op) = text_op {
        let base = String::from_utf8(bytes.clone()).expect("serialised TOML is UTF-8");
        if let Some((b, w)) = mutate_text(&base, op, rng) {
            bytes = b;
            ops.push(op);
            what.push(w);
        }
    }
    Mutant {
        bytes,
        ops,
        what,
        docs,
    }
}

// ---------------------------------------------------------------------------------------------
// Judging one mutant.

/// How a mutant ended.
#[derive(Debug)]
enum End {
    /// Refused with a message naming an existing file and field; `whole_file` when it names no
    /// field (the file does not read or parse).
    Refused { message: String, whole_file: bool },
    /// Loaded, flown and judged.
    Ran,
    /// A panic, or an error that does not name a file and field of the run.
    Crash(String),
}

/// A file of the run as the fuzz test wrote it: its name in messages, its text as parsed
/// (`None` if it does not parse), and the documents it was made from (the shipped file, and the
/// structured mutant a textual mutation was applied to), where a field it lacks may be one the
/// mutant removed or a textual mutation hid.
struct FileView<'a> {
    shown: String,
    parsed: Option<Value>,
    made_from: Vec<&'a Value>,
}

fn parse_doc(bytes: &[u8]) -> Option<Value> {
    let text = std::str::from_utf8(bytes).ok()?;
    if text.len() as u64 > plant::spec::MAX_FILE_BYTES {
        return None;
    }
    text.parse::<toml::Table>().ok().map(Value::Table)
}

/// Whether an error is as the issue asks: its file is one of the run's, its field exists there
/// (or was removed by the mutant), or it names no field because the file does not parse.
fn judge_error(file: &str, field: &str, message: &str, files: &[FileView]) -> Result<bool, String> {
    if !message.starts_with(&format!("{file}: ")) {
        return Err(format!(
            "the message does not start with its file: {message}"
        ));
    }
    let Some(view) = files.iter().find(|f| f.shown == file) else {
        return Err(format!("names `{file}`, not a file of the run: {message}"));
    };
    if field.is_empty() {
        return match view.parsed {
            None => Ok(true),
            Some(_) => Err(format!("names no field, though the file parses: {message}")),
        };
    }
    if !message.contains(&format!("field `{field}`")) {
        return Err(format!(
            "the message does not name field `{field}`: {message}"
        ));
    }
    let Some(path) = parse_path(field) else {
        return Err(format!("field `{field}` is not a path: {message}"));
    };
    let here = view
        .parsed
        .as_ref()
        .is_some_and(|d| resolve(d, &path).is_some());
    let made_from = view.made_from.iter().any(|d| resolve(d, &path).is_some());
    // A key the file must have and does not: its table is there, the message says so.
    let missing = match path.split_last() {
        Some((Seg::Key(k), parent)) => {
            message.contains("missing")
                && message.contains(&format!("`{k}`"))
                && view
                    .parsed
                    .as_ref()
                    .is_some_and(|d| resolve(d, parent).is_some())
        }
        _ => false,
    };
    if here || made_from || missing {
        Ok(false)
    } else {
        Err(format!("field `{field}` is not in the file: {message}"))
    }
}

fn names(e: &RunError) -> Option<(&str, &str)> {
    match e {
        RunError::Scenario(e) => Some((&e.file, &e.field)),
        RunError::Robot(e) => Some((&e.file, &e.field)),
        RunError::Sim(_) => None,
    }
}

fn judge(inputs: &Inputs, files: &[FileView]) -> End {
    let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| match inputs.load() {
        Ok(mut loaded) => {
            loaded.run.run_to_end();
            let report = loaded.run.report(false);
            assert!(report.simulated > 0.0);
            Ok(())
        }
        Err(e) => Err(e),
    }));
    match outcome {
        Ok(Ok(())) => End::Ran,
        Ok(Err(e)) => {
            let message = e.to_string();
            let Some((file, field)) = names(&e) else {
                return End::Crash(format!("an error naming no file: {message}"));
            };
            match judge_error(file, field, &message, files) {
                Ok(whole_file) => End::Refused {
                    message,
                    whole_file,
                },
                Err(why) => End::Crash(why),
            }
        }
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            End::Crash(format!("panicked: {msg}"))
        }
    }
}

/// The binary on the same inputs: exit 2 with the same message when the library refused them,
/// 0 or 1 when it flew them; never a signal; within [`HANG`].
fn judge_binary(scenario: &str, robot: Option<&Path>, library: &End) -> Result<(), String> {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    cmd.current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args([
            "--no-log",
            "--seed",
            "1",
            "--duration",
            &FLY.to_string(),
            "--scenario",
            scenario,
        ])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    if let Some(r) = robot {
        cmd.arg("--robot").arg(r);
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("fsw-sim did not start: {e}"))?;
    let started = Instant::now();
    // Read while it runs: a message longer than the pipe holds would otherwise stop it.
    let reader = child.stderr.take().map(|mut e| {
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = std::io::Read::read_to_string(&mut e, &mut text);
            text
        })
    });
    let status = loop {
        if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
            break s;
        }
        if started.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("fsw-sim hung for {HANG:?}"));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = reader.and_then(|r| r.join().ok()).unwrap_or_default();
    match (library, status.code()) {
        (_, None) => Err(format!("fsw-sim was killed: {status}; stderr: {stderr}")),
        (End::Refused { message, .. }, Some(2)) if stderr == format!("fsw-sim: {message}\n") => {
            Ok(())
        }
        (End::Ran, Some(0 | 1)) => Ok(()),
        (_, Some(code)) => Err(format!(
            "fsw-sim exited {code} (library: {library:?}); stderr: {stderr}"
        )),
    }
}

// ---------------------------------------------------------------------------------------------

struct Source {
    /// `robot` or the scenario's name.
    name: String,
    text: String,
    doc: Value,
}

struct Tally {
    mutants: usize,
    refused: usize,
    whole_file: usize,
    ran: usize,
    binary: usize,
    crashes: Vec<String>,
    ops: BTreeMap<Op, usize>,
}

/// Per worker, the mutant it is on and since when (for the hang watchdog).
type Busy = Vec<Mutex<Option<(usize, Instant)>>>;

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn seeded_mutants_of_every_shipped_file_are_refused_with_file_and_field_or_fly() {
    let started = Instant::now();
    let seed = env_or("FREEFLYER_FUZZ_SEED", SEED);
    let per_file = env_or("FREEFLYER_FUZZ_MUTANTS", MUTANTS_PER_FILE as u64) as usize;
    let mut sources = vec![Source {
        name: "robot".into(),
        text: plant::ROBOT_TOML.into(),
        doc: Value::Table(plant::ROBOT_TOML.parse().expect("the robot file parses")),
    }];
    for (name, text) in BUILTIN {
        sources.push(Source {
            name: name.to_string(),
            text: text.to_string(),
            doc: Value::Table(text.parse().expect("a shipped scenario parses")),
        });
    }
    let robot_doc = sources[0].doc.clone();
    let scenario_docs: Vec<Value> = sources[1..].iter().map(|s| s.doc.clone()).collect();
    let sources = Arc::new(sources);
    let total = per_file * sources.len();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("fuzz-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let workers = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .clamp(1, 4);
    let next = Arc::new(AtomicUsize::new(0));
    // What each worker is on and since when, for the hang watchdog.
    let busy: Arc<Busy> = Arc::new((0..workers).map(|_| Mutex::new(None)).collect());
    let tally = Arc::new(Mutex::new(Tally {
        mutants: 0,
        refused: 0,
        whole_file: 0,
        ran: 0,
        binary: 0,
        crashes: Vec::new(),
        ops: BTreeMap::new(),
    }));
    let examples: Arc<Mutex<BTreeMap<String, String>>> = Arc::default();
    let handles: Vec<_> = (0..workers)
        .map(|w| {
            let (sources, next, busy, tally, examples, dir) = (
                Arc::clone(&sources),
                Arc::clone(&next),
                Arc::clone(&busy),
                Arc::clone(&tally),
                Arc::clone(&examples),
                dir.clone(),
            );
            let (robot_doc, scenario_docs) = (robot_doc.clone(), scenario_docs.clone());
            std::thread::Builder::new()
                .name(format!("fuzz-{w}"))
                // The binary's main thread has 8 MiB; the reader's nesting limit needs far less.
                .stack_size(8 << 20)
                .spawn(move || {
                    loop {
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        if i >= total {
                            break;
                        }
                        *busy[w].lock().unwrap() = Some((i, Instant::now()));
                        let src = &sources[i % sources.len()];
                        let mut rng =
                            Rng::new(seed ^ (i as u64).wrapping_mul(0xa076_1d64_78bd_642f));
                        let m = make_mutant(&src.doc, &src.text, &mut rng);
                        let mutant_path = dir.join(format!("w{w}-{}.toml", src.name));
                        std::fs::write(&mutant_path, &m.bytes).unwrap();
                        let mutant_shown = mutant_path.display().to_string();
                        let parsed = parse_doc(&m.bytes);
                        let (scenario_arg, robot_arg, files) = if src.name == "robot" {
                            // The robot file mutated, under a shipped scenario (by name).
                            let k = (i / sources.len()) % BUILTIN.len();
                            let name = BUILTIN[k].0;
                            (
                                name.to_string(),
                                Some(mutant_path.clone()),
                                vec![
                                    FileView {
                                        shown: mutant_shown.clone(),
                                        parsed,
                                        made_from: std::iter::once(&robot_doc)
                                            .chain(&m.docs)
                                            .collect(),
                                    },
                                    FileView {
                                        shown: format!("assets/scenarios/{name}.toml"),
                                        parsed: Some(scenario_docs[k].clone()),
                                        made_from: Vec::new(),
                                    },
                                ],
                            )
                        } else {
                            let k = i % sources.len() - 1;
                            (
                                mutant_shown.clone(),
                                None,
                                vec![
                                    FileView {
                                        shown: mutant_shown.clone(),
                                        parsed,
                                        made_from: std::iter::once(&scenario_docs[k])
                                            .chain(&m.docs)
                                            .collect(),
                                    },
                                    FileView {
                                        shown: BUILTIN_ROBOT.to_string(),
                                        parsed: Some(robot_doc.clone()),
                                        made_from: Vec::new(),
                                    },
                                ],
                            )
                        };
                        let inputs = Inputs {
                            scenario: &scenario_arg,
                            robot: robot_arg.as_deref(),
                            options: RunOptions {
                                seed: 1,
                                duration: Some(FLY),
                            },
                        };
                        let mut end = judge(&inputs, &files);
                        let mut through_binary = false;
                        if i % BINARY_EVERY == 0 && !matches!(end, End::Crash(_)) {
                            through_binary = true;
                            if let Err(why) =
                                judge_binary(&scenario_arg, robot_arg.as_deref(), &end)
                            {
                                end = End::Crash(why);
                            }
                        }
                        let mut t = tally.lock().unwrap();
                        t.mutants += 1;
                        t.binary += usize::from(through_binary);
                        for op in &m.ops {
                            *t.ops.entry(*op).or_default() += 1;
                        }
                        match &end {
                            End::Refused {
                                message,
                                whole_file,
                            } => {
                                t.refused += 1;
                                t.whole_file += usize::from(*whole_file);
                                if let [op] = m.ops[..] {
                                    examples
                                        .lock()
                                        .unwrap()
                                        .entry(format!("{op:?}"))
                                        .or_insert_with(|| message.clone());
                                }
                            }
                            End::Ran => t.ran += 1,
                            End::Crash(why) => {
                                let keep = dir.join(format!("failed-{i}-{}.toml", src.name));
                                let _ = std::fs::copy(&mutant_path, &keep);
                                t.crashes.push(format!(
                                    "mutant {i} of {} (seed {seed}; {}): {why}\n    kept as {}",
                                    src.name,
                                    m.what.join("; "),
                                    keep.display()
                                ));
                            }
                        }
                        drop(t);
                        *busy[w].lock().unwrap() = None;
                    }
                })
                .unwrap()
        })
        .collect();
    // The watchdog: a mutant that takes longer than HANG fails the test (its worker is left).
    loop {
        if handles.iter().all(|h| h.is_finished()) {
            break;
        }
        for (w, slot) in busy.iter().enumerate() {
            if let Some((i, since)) = *slot.lock().unwrap()
                && since.elapsed() > HANG
            {
                panic!(
                    "mutant {i} (seed {seed}) hung for more than {HANG:?}; worker {w}'s file is \
                     in {}",
                    dir.display()
                );
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for h in handles {
        if h.join().is_err() {
            panic!("a fuzz worker panicked outside a mutant (see above)");
        }
    }
    let t = tally.lock().unwrap();
    for (op, example) in examples.lock().unwrap().iter() {
        println!("{op}: e.g. {example}");
    }
    let summary = format!(
        "fuzz_inputs: {} mutants (seed {seed}, {} files): {} refused with file and field ({} of \
         them the whole file), {} flown, {} also through fsw-sim, {} crashes; {:.1} s",
        t.mutants,
        sources.len(),
        t.refused,
        t.whole_file,
        t.ran,
        t.binary,
        t.crashes.len(),
        started.elapsed().as_secs_f64()
    );
    // Past the test harness's capture, so that every run's log shows the counts.
    let _ = writeln!(std::io::stderr(), "{summary}\n  by mutation: {:?}", t.ops);
    assert!(t.crashes.is_empty(), "{summary}\n{}", t.crashes.join("\n"));
    if t.crashes.is_empty() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert_eq!(t.mutants, total);
    assert!(
        t.mutants >= 2000 || per_file < MUTANTS_PER_FILE,
        "{summary}"
    );
    // Both ends are exercised, and every kind of mutation is tried.
    assert!(
        t.refused * 10 > t.mutants && t.ran * 10 > t.mutants,
        "{summary}"
    );
    for op in OPS {
        assert!(
            t.ops.get(&op).copied().unwrap_or(0) * 100 >= t.mutants,
            "{op:?} too rare: {:?}",
            t.ops
        );
    }
}

/// The judge itself: an error is accepted only when it starts with a file of the run and names
/// a field that is there, that the mutant removed, or a missing key whose table is there; a
/// message without a field only when the file does not parse.
#[test]
fn the_judge_refuses_errors_that_name_the_wrong_file_or_field() {
    let parsed = parse_doc(b"[a]\nb = 1\nc = [1, 2]\n").expect("parses");
    let original = parse_doc(b"[a]\nb = 1\nd = 2\n").expect("parses");
    let files = [FileView {
        shown: "x.toml".into(),
        parsed: Some(parsed),
        made_from: vec![&original],
    }];
    let judge = |file: &str, field: &str, message: &str| judge_error(file, field, message, &files);
    assert_eq!(
        judge("x.toml", "a.b", "x.toml: field `a.b`: bad"),
        Ok(false)
    );
    assert_eq!(
        judge("x.toml", "a.c[1]", "x.toml: field `a.c[1]`: bad"),
        Ok(false)
    );
    // Removed by the mutant: it is in the file the mutant was made from.
    assert_eq!(
        judge("x.toml", "a.d", "x.toml: field `a.d`: bad"),
        Ok(false)
    );
    assert_eq!(
        judge("x.toml", "a.e", "x.toml: field `a.e`: missing field `e`"),
        Ok(false)
    );
    assert!(judge("x.toml", "a.e", "x.toml: field `a.e`: bad").is_err());
    assert!(judge("x.toml", "a.c[2]", "x.toml: field `a.c[2]`: bad").is_err());
    assert!(judge("x.toml", "a.b", "x.toml: field `a.c`: bad").is_err());
    assert!(judge("x.toml", "a..b", "x.toml: field `a..b`: bad").is_err());
    assert!(judge("y.toml", "a.b", "y.toml: field `a.b`: bad").is_err());
    assert!(judge("x.toml", "a.b", "field `a.b`: bad").is_err());
    // No field: only for a file that does not parse.
    assert!(judge("x.toml", "", "x.toml: bad").is_err());
    let unparsed = [FileView {
        shown: "x.toml".into(),
        parsed: None,
        made_from: vec![],
    }];
    assert_eq!(
        judge_error("x.toml", "", "x.toml: not UTF-8", &unparsed),
        Ok(true)
    );
}

/// The same seed gives the same mutant, another seed another one, and a mutant differs from
/// the file it was made from.
#[test]
fn mutants_are_seeded() {
    let doc = Value::Table(plant::ROBOT_TOML.parse().expect("the robot file parses"));
    let make = |seed| make_mutant(&doc, plant::ROBOT_TOML, &mut Rng::new(seed)).bytes;
    for seed in 0..50 {
        let m = make(seed);
        assert_eq!(m, make(seed), "seed {seed}");
        assert_ne!(m, plant::ROBOT_TOML.as_bytes(), "seed {seed}");
    }
    assert_ne!(make(1), make(2));
}
