//! Format-blind mutators: bytes and text.
//!
//! Every mutator takes the random stream of one mutant and returns a short
//! description of what it did (printed with a failure, so a reader knows
//! the mutation without re-running it). Sizes stay bounded: no mutant grows
//! past [`MAX_GROWN_BYTES`] beyond its seed.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Most bytes any one mutation adds to an input.
pub const MAX_GROWN_BYTES: usize = 256 * 1024;
/// Nesting depth of the "deep nesting" text mutation (parsers that recurse
/// per level must refuse it, not overflow the stack).
pub const DEEP_NESTING_LEVELS: usize = 2_000;

/// Values that break arithmetic, for integer fields of `width` bytes
/// currently holding `current`.
pub fn interesting_values(width: usize, current: u64) -> Vec<u64> {
    let max = if width >= 8 {
        u64::MAX
    } else {
        (1u64 << (8 * width)) - 1
    };
    let mut v = vec![
        0,
        1,
        max,
        max - 1,
        max / 2,
        max / 2 + 1,
        current.wrapping_add(1) & max,
        current.wrapping_sub(1) & max,
        current.wrapping_mul(2) & max,
    ];
    if width >= 4 {
        v.extend([1 << 31, 1 << 32 & max, (1 << 31) - 1]);
    }
    if width >= 8 {
        v.extend([1 << 63, 1 << 40, 1 << 31, 1 << 32]);
    }
    v
}

/// Writes `value` little-endian into `width` bytes at `at` (clipped to the
/// buffer).
pub fn put_le(data: &mut [u8], at: usize, width: usize, value: u64) {
    for (i, b) in value.to_le_bytes().iter().take(width).enumerate() {
        if let Some(slot) = data.get_mut(at + i) {
            *slot = *b;
        }
    }
}

/// Reads `width` little-endian bytes at `at` (0 past the end).
pub fn get_le(data: &[u8], at: usize, width: usize) -> u64 {
    let mut out = [0u8; 8];
    for (i, slot) in out.iter_mut().take(width).enumerate() {
        *slot = data.get(at + i).copied().unwrap_or(0);
    }
    u64::from_le_bytes(out)
}

fn random_bytes(rng: &mut ChaCha8Rng, n: usize) -> Vec<u8> {
    (0..n).map(|_| rng.random::<u8>()).collect()
}

fn pos(rng: &mut ChaCha8Rng, len: usize) -> usize {
    if len == 0 {
        0
    } else {
        rng.random_range(0..len)
    }
}

/// One random byte-level mutation of `data`, anywhere in it.
pub fn mutate_bytes(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) -> String {
    mutate_bytes_in(rng, data, 0..usize::MAX)
}

/// One random byte-level mutation, placed inside `range` of `data` where
/// the mutation has a position (so structure-aware callers can aim it).
pub fn mutate_bytes_in(
    rng: &mut ChaCha8Rng,
    data: &mut Vec<u8>,
    range: std::ops::Range<usize>,
) -> String {
    let start = range.start.min(data.len());
    let end = range.end.min(data.len()).max(start);
    let span = end - start;
    let at = |rng: &mut ChaCha8Rng| start + pos(rng, span);
    match rng.random_range(0..12u32) {
        0 => {
            let n = *[1usize, 1, 2, 4, 8, 32]
                .get(rng.random_range(0..6))
                .unwrap_or(&1);
            if span == 0 {
                return "no bytes to flip".into();
            }
            let mut bits = Vec::new();
            for _ in 0..n {
                let p = at(rng);
                let bit = rng.random_range(0..8u32);
                data[p] ^= 1 << bit;
                bits.push(format!("{p}.{bit}"));
            }
            format!("flipped {n} bits (byte.bit {})", bits.join(" "))
        }
        1 => {
            if span == 0 {
                return "no byte to set".into();
            }
            let p = at(rng);
            let v = *[0u8, 0xFF, 0x7F, 0x80, 1, rng.random::<u8>()]
                .get(rng.random_range(0..6))
                .unwrap_or(&0);
            data[p] = v;
            format!("set byte {p} to {v:#04x}")
        }
        2 | 3 => {
            let width = *[2usize, 4, 8].get(rng.random_range(0..3)).unwrap_or(&4);
            if span < width {
                return "too short for an integer".into();
            }
            let p = start + rng.random_range(0..=span - width);
            let current = get_le(data, p, width);
            let values = interesting_values(width, current);
            let v = values[rng.random_range(0..values.len())];
            let big_endian = rng.random_bool(0.2);
            let mut bytes = v.to_le_bytes()[..width].to_vec();
            if big_endian {
                bytes.reverse();
            }
            data[p..p + width].copy_from_slice(&bytes);
            format!(
                "wrote u{} {v} ({}) at byte {p}",
                8 * width,
                if big_endian { "BE" } else { "LE" }
            )
        }
        4 => {
            let cut = at(rng);
            data.truncate(cut);
            format!("truncated to {cut} bytes")
        }
        5 => {
            let n = rng.random_range(1..=4096usize);
            let how = rng.random_range(0..3u32);
            let tail: Vec<u8> = match how {
                0 => vec![0; n],
                1 => random_bytes(rng, n),
                _ => {
                    let from = data.len().saturating_sub(n);
                    data[from..].to_vec()
                }
            };
            data.extend_from_slice(&tail);
            format!(
                "appended {} {} bytes",
                tail.len(),
                ["zero", "random", "repeated-tail"][how as usize]
            )
        }
        6 => {
            let p = at(rng);
            let n = rng.random_range(1..=64usize);
            let bytes = random_bytes(rng, n);
            data.splice(p..p, bytes);
            format!("inserted {n} random bytes at {p}")
        }
        7 => {
            let p = at(rng);
            let n = rng
                .random_range(1..=256usize)
                .min(data.len() - p.min(data.len()));
            data.drain(p..p + n);
            format!("deleted {n} bytes at {p}")
        }
        8 => {
            if span == 0 {
                return "nothing to duplicate".into();
            }
            let p = at(rng);
            let n = rng.random_range(1..=1024usize).min(end - p);
            let copy = data[p..p + n].to_vec();
            let q = at(rng);
            data.splice(q..q, copy);
            format!("copied {n} bytes from {p} to {q}")
        }
        9 => {
            if span < 2 {
                return "nothing to swap".into();
            }
            let n = rng.random_range(1..=span / 2).min(512);
            let a = start + rng.random_range(0..=span - 2 * n);
            let b = a + n + rng.random_range(0..=(end - a - 2 * n));
            for i in 0..n {
                data.swap(a + i, b + i);
            }
            format!("swapped {n} bytes at {a} and {b}")
        }
        10 => {
            if span == 0 {
                return "nothing to repeat".into();
            }
            let p = at(rng);
            let n = rng.random_range(1..=64usize).min(end - p);
            let times = rng.random_range(2..=(MAX_GROWN_BYTES / n.max(1)).min(4096));
            let unit = data[p..p + n].to_vec();
            let repeated: Vec<u8> = unit.iter().copied().cycle().take(n * times).collect();
            data.splice(p..p + n, repeated);
            format!("repeated {n} bytes at {p} {times} times")
        }
        _ => {
            if span == 0 {
                return "nothing to fill".into();
            }
            let p = at(rng);
            let n = rng.random_range(1..=256usize).min(end - p);
            let v = if rng.random_bool(0.5) { 0 } else { 0xFF };
            data[p..p + n].fill(v);
            format!("filled {n} bytes at {p} with {v:#04x}")
        }
    }
}

/// Numbers a text field is replaced with: huge, tiny, negative, not finite,
/// not representable.
pub const HOSTILE_NUMBERS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e309",
    "nan",
    "NaN",
    "inf",
    "-inf",
    ".nan",
    ".inf",
    "-.inf",
    "0",
    "-0",
    "-1",
    "0.0",
    "1e-320",
    "4294967295",
    "4294967296",
    "-4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "100000",
    "99999999999999999999999999999999",
    "1e15",
    "0x7fffffff",
    "1_000_000",
];

/// Spans of numbers in `text` (digits with sign, point, exponent).
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts = c.is_ascii_digit()
            || ((c == b'-' || c == b'+' || c == b'.')
                && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && !after_word {
            let s = i;
            i += 1;
            while i < text.len()
                && (text[i].is_ascii_digit()
                    || matches!(text[i], b'.' | b'e' | b'E' | b'_')
                    || ((text[i] == b'-' || text[i] == b'+') && matches!(text[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            spans.push((s, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn line_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut s = 0;
    for (i, &c) in text.iter().enumerate() {
        if c == b'\n' {
            spans.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < text.len() {
        spans.push((s, text.len()));
    }
    spans
}

/// The syntax family of a text format, for the nesting and key mutations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextSyntax {
    Toml,
    Yaml,
    Json,
    Csv,
}

/// One random text-aware mutation (numbers, lines, keys, nesting).
pub fn mutate_text(rng: &mut ChaCha8Rng, data: &mut Vec<u8>, syntax: TextSyntax) -> String {
    match rng.random_range(0..9u32) {
        0..=2 => {
            let spans = number_spans(data);
            if spans.is_empty() {
                return mutate_bytes(rng, data);
            }
            let (s, e) = spans[rng.random_range(0..spans.len())];
            let with = HOSTILE_NUMBERS[rng.random_range(0..HOSTILE_NUMBERS.len())];
            let old = String::from_utf8_lossy(&data[s..e]).into_owned();
            data.splice(s..e, with.bytes());
            format!("number `{old}` at byte {s} replaced with `{with}`")
        }
        3 => {
            let lines = line_spans(data);
            if lines.is_empty() {
                return mutate_bytes(rng, data);
            }
            let (s, e) = lines[rng.random_range(0..lines.len())];
            let line = data[s..e].to_vec();
            let wanted = *[2usize, 2, 3, 1000]
                .get(rng.random_range(0..4))
                .unwrap_or(&2);
            // Bounded growth, however long the line is.
            let times = wanted.min(MAX_GROWN_BYTES / line.len().max(1)).max(2);
            let mut copy = Vec::new();
            for _ in 1..times {
                copy.extend_from_slice(&line);
                if !line.ends_with(b"\n") {
                    copy.push(b'\n');
                }
            }
            data.splice(e..e, copy);
            format!("line at byte {s} repeated {times} times (duplicate keys)")
        }
        4 => {
            let lines = line_spans(data);
            if lines.is_empty() {
                return mutate_bytes(rng, data);
            }
            let (s, e) = lines[rng.random_range(0..lines.len())];
            data.drain(s..e);
            format!("line at byte {s} removed")
        }
        5 => {
            let lines = line_spans(data);
            if lines.len() < 2 {
                return mutate_bytes(rng, data);
            }
            let a = rng.random_range(0..lines.len());
            let b = rng.random_range(0..lines.len());
            let (a, b) = (a.min(b), a.max(b));
            if a == b {
                return "line swapped with itself".into();
            }
            let mut parts: Vec<Vec<u8>> = lines.iter().map(|&(s, e)| data[s..e].to_vec()).collect();
            parts.swap(a, b);
            *data = parts.concat();
            format!("lines {a} and {b} swapped")
        }
        6 => {
            let (open, close, prefix): (&str, &str, &str) = match syntax {
                TextSyntax::Toml => ("[", "]", "deep = "),
                TextSyntax::Yaml => ("[", "]", "deep: "),
                TextSyntax::Json => ("[", "]", ""),
                TextSyntax::Csv => ("\"", "\"", ""),
            };
            let levels = if rng.random_bool(0.5) {
                DEEP_NESTING_LEVELS
            } else {
                rng.random_range(2..200)
            };
            let closed = rng.random_bool(0.5);
            let mut text = String::from(prefix);
            text.push_str(&open.repeat(levels));
            if closed {
                text.push_str(&close.repeat(levels));
            }
            text.push('\n');
            let lines = line_spans(data);
            let at = if syntax == TextSyntax::Json {
                // Inside the document, after an opening brace or comma.
                let candidates: Vec<usize> = data
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| matches!(c, b'[' | b':' | b','))
                    .map(|(i, _)| i + 1)
                    .collect();
                if candidates.is_empty() {
                    0
                } else {
                    candidates[rng.random_range(0..candidates.len())]
                }
            } else {
                lines.first().map_or(0, |_| 0)
            };
            data.splice(at..at, text.bytes());
            format!(
                "{levels} levels of nesting ({}) inserted at byte {at}",
                if closed { "closed" } else { "unclosed" }
            )
        }
        7 => {
            let junk: &[&str] = match syntax {
                TextSyntax::Toml => &[
                    "[image]\n",
                    "[[robots]]\n",
                    "= = =\n",
                    "x = \"\\u0000\"\n",
                    "\"\" = 1\n",
                    "a.b.c.d.e.f = 1\n",
                    "width = 1e999\n",
                    "key = 1979-05-27T07:32:00Z\n",
                ],
                TextSyntax::Yaml => &[
                    "image_width: -1\n",
                    "&a [*a]\n",
                    "camera_matrix: !!binary AAAA\n",
                    "? [a, b]\n: c\n",
                    "data: [1, 2, 3\n",
                    "%YAML 9.9\n",
                    "rows: 100000\ncols: 100000\n",
                    "x: *undefined\n",
                ],
                TextSyntax::Json => &["{", "}", "null", "\"\\ud800\"", "1e99999", ",,", "[]"],
                TextSyntax::Csv => &[
                    ",,,,\n",
                    "t,x,y,theta\n",
                    "\"\n",
                    "1,2\n",
                    "nan,nan,nan,nan\n",
                ],
            };
            let piece = junk[rng.random_range(0..junk.len())];
            let lines = line_spans(data);
            let at = if lines.is_empty() {
                0
            } else {
                lines[rng.random_range(0..lines.len())].0
            };
            data.splice(at..at, piece.bytes());
            format!("inserted {piece:?} at byte {at}")
        }
        _ => {
            // A long value: a string of many bytes where a short one was.
            let n = rng.random_range(1000..MAX_GROWN_BYTES / 2);
            let at = pos(rng, data.len() + 1);
            let filler = if rng.random_bool(0.5) { b'9' } else { b'a' };
            data.splice(at..at, std::iter::repeat_n(filler, n));
            format!("{n} bytes of `{}` inserted at byte {at}", filler as char)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn numbers_are_found_where_they_stand_alone() {
        let text = b"width = 768\nmm = [3.229, -1e-3]\nkey2 = 5\n";
        let spans: Vec<String> = number_spans(text)
            .iter()
            .map(|&(s, e)| String::from_utf8_lossy(&text[s..e]).into_owned())
            .collect();
        assert_eq!(spans, ["768", "3.229", "-1e-3", "5"]);
    }

    #[test]
    fn byte_mutations_stay_bounded_and_repeatable() {
        let seed: Vec<u8> = (0..=255u8).cycle().take(5000).collect();
        for i in 0..2000u64 {
            let mut a = seed.clone();
            let mut b = seed.clone();
            let da = mutate_bytes(&mut ChaCha8Rng::seed_from_u64(i), &mut a);
            let db = mutate_bytes(&mut ChaCha8Rng::seed_from_u64(i), &mut b);
            assert_eq!((a.clone(), da), (b, db));
            assert!(
                a.len() <= seed.len() + MAX_GROWN_BYTES + 4096,
                "{}",
                a.len()
            );
        }
    }
}
