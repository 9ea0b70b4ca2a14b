//! A small deterministic mutation fuzzer for the parser smoke tests: byte
//! flips, truncation, duplication, splices between seeds, and replacement of
//! numbers (in text or in JSON) by huge, NaN, negative and boundary values.
//! Same seed, same cases: a failure in CI reproduces locally.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

/// Numbers that have broken parsers: overflow, NaN, subnormals, negatives,
/// integer limits, glTF component types.
pub const HOSTILE_NUMBERS: &[&str] = &[
    "0",
    "-1",
    "-0",
    "1e308",
    "-1e308",
    "1e38",
    "1e-45",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e9",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "9999999999999",
    "0.5",
    "5126",
    "5121",
    "65535",
    "1024",
    "20000",
];

/// The mutator's random source: the generator's SplitMix64 (deterministic), with picks.
#[derive(Debug, Clone)]
pub struct Rng(quadruped_synth::rng::Rng);

impl Rng {
    pub fn new(seed: u64) -> Self {
        // The generator's SplitMix64, started where this mutator's stream always started.
        Rng(quadruped_synth::rng::Rng::new(seed ^ 0x5DEE_CE66_D1A4_F87B ^ splitmix::GAMMA))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Byte ranges of the ASCII numbers in `data` (digits with sign, point, exponent).
fn number_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < data.len() {
        if data[i].is_ascii_digit() {
            let mut start = i;
            if start > 0 && data[start - 1] == b'-' {
                start -= 1;
            }
            while i < data.len() && (data[i].is_ascii_digit() || matches!(data[i], b'.' | b'e' | b'E' | b'+' | b'-')) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// One to four random edits of `seed`; `others` are spliced from.
pub fn mutate_bytes(rng: &mut Rng, seed: &[u8], others: &[Vec<u8>]) -> Vec<u8> {
    let mut d = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = d.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                d[i] = *rng.pick(&[0u8, 0xff, b'{', b'}', b'\n', b' ', b'-', b'9', b'"', b',', b'[', b'0']);
            }
            2 => d.truncate(rng.below(len + 1)),
            3 if len > 0 => {
                // Duplicate a range in place (repeated joints, lines, commands).
                let a = rng.below(len);
                let b = (a + 1 + rng.below(256)).min(len);
                let chunk = d[a..b].to_vec();
                for _ in 0..1 + rng.below(8) {
                    d.splice(b..b, chunk.iter().copied());
                }
            }
            4 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(64)).min(len);
                d.drain(a..b);
            }
            5 if !others.is_empty() => {
                // Splice: our head, another seed's tail.
                let o = rng.pick(others);
                let (a, b) = (rng.below(len + 1), rng.below(o.len() + 1));
                d.truncate(a);
                d.extend_from_slice(&o[b..]);
            }
            6 | 7 => {
                let spans = number_spans(&d);
                if !spans.is_empty() {
                    let (a, b) = *rng.pick(&spans);
                    d.splice(a..b, rng.pick(HOSTILE_NUMBERS).bytes());
                }
            }
            _ if len > 0 => {
                // A binary little-endian field overwritten (sizes in headers).
                let i = rng.below(len);
                let v = *rng.pick(&[u64::MAX, 0, 1 << 40, u32::MAX as u64, 0x7f80_0000, 0x0000_0001]);
                for (k, b) in v.to_le_bytes().iter().take(8).enumerate() {
                    if i + k < d.len() {
                        d[i + k] = *b;
                    }
                }
            }
            _ => d.push(b'0'),
        }
    }
    d
}

/// One to three edits of a JSON value: a number or string replaced by a
/// hostile value, a key removed, an array element duplicated or dropped.
pub fn mutate_json(rng: &mut Rng, seed: &serde_json::Value) -> serde_json::Value {
    let mut v = seed.clone();
    for _ in 0..1 + rng.below(3) {
        let count = count_nodes(&v);
        let target = rng.below(count);
        let mut k = 0;
        edit_node(&mut v, target, &mut k, rng);
    }
    v
}

fn count_nodes(v: &serde_json::Value) -> usize {
    1 + match v {
        serde_json::Value::Array(a) => a.iter().map(count_nodes).sum(),
        serde_json::Value::Object(o) => o.values().map(count_nodes).sum(),
        _ => 0,
    }
}

fn hostile_value(rng: &mut Rng) -> serde_json::Value {
    use serde_json::{Value, json};
    match rng.below(10) {
        0 => json!(-1),
        1 => json!(0),
        2 => json!(1e308),
        3 => json!(u64::MAX),
        4 => json!(*rng.pick(&[5126u64, 5121, 5123, 5125, 5120, 1_000_000_000, 4294967295, 2])),
        9 => json!(*rng.pick(&[0.5, 1e-45, -1e38, 3.5])),
        5 => json!("/dev/zero"),
        6 => Value::Null,
        _ => json!(*rng.pick(&["", "nan", "../../etc/passwd", "x", "1e999", "f64-be", "mann-1999"])),
    }
}

fn edit_node(v: &mut serde_json::Value, target: usize, k: &mut usize, rng: &mut Rng) -> bool {
    use serde_json::Value;
    if *k == target {
        match v {
            Value::Array(a) if !a.is_empty() && rng.below(2) == 0 => {
                let i = rng.below(a.len());
                if rng.below(2) == 0 {
                    let e = a[i].clone();
                    a.insert(i, e);
                } else {
                    a.remove(i);
                }
            }
            Value::Object(o) if !o.is_empty() && rng.below(2) == 0 => {
                let key = o.keys().nth(rng.below(o.len())).cloned().unwrap_or_default();
                o.remove(&key);
            }
            // Numbers kept in strings (safetensors metadata: "hidden": "512").
            Value::String(s) if s.parse::<f64>().is_ok() && rng.below(2) == 0 => {
                *v = Value::String(rng.pick(HOSTILE_NUMBERS).to_string());
            }
            _ => *v = hostile_value(rng),
        }
        return true;
    }
    *k += 1;
    match v {
        Value::Array(a) => a.iter_mut().any(|e| edit_node(e, target, k, rng)),
        Value::Object(o) => o.values_mut().any(|e| edit_node(e, target, k, rng)),
        _ => false,
    }
}

/// Printable form of a failing case for the panic message.
pub fn show(case: &[u8]) -> String {
    let text = String::from_utf8_lossy(&case[..case.len().min(600)]).into_owned();
    format!("{} bytes, starting {text:?}", case.len())
}

/// Runs `check` on every case, reporting the first one that panics (with its
/// index and content) and any case slower than `per_case`. Returns how many
/// the parser accepted, so callers can assert that mutations mostly fail
/// and the seeds were valid.
pub fn run_cases(
    parser: &str,
    cases: impl IntoIterator<Item = Vec<u8>>,
    per_case: Duration,
    mut check: impl FnMut(&[u8]) -> bool,
) -> (usize, usize) {
    let (mut accepted, mut total) = (0, 0);
    let start = Instant::now();
    for (i, case) in cases.into_iter().enumerate() {
        let t = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| check(&case)));
        match r {
            Ok(ok) => accepted += ok as usize,
            Err(_) => panic!("{parser}: case {i} panicked instead of returning an error: {}", show(&case)),
        }
        let took = t.elapsed();
        assert!(took <= per_case, "{parser}: case {i} took {took:?} (limit {per_case:?}): {}", show(&case));
        total += 1;
    }
    eprintln!("{parser}: {total} cases, {accepted} accepted, {:.2?}", start.elapsed());
    (accepted, total)
}
