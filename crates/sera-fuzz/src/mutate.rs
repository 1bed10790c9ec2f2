//! Mutations: byte-level (flips, interesting bytes, deletions, duplications, truncation,
//! splices of another input) and token-level for the text formats (a number replaced by a
//! value that has broken readers before: NaN, infinities, zero, huge and negative numbers,
//! the largest integers).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Values that break numeric code: non-finite, zero, huge, negative, integer limits.
const TOKENS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-300",
    "-1",
    "2",
    "18446744073709551615",
    "18446744073709551616",
    "4294967295",
    "9007199254740993",
    "0.0",
    "1e400",
    "\"\"",
    "null",
    "[]",
    "{}",
    "true",
];

/// Bytes that end or start structure in the text formats.
const BYTES: &[u8] = b"\0\xff\x7f\x80\"'<>/=[]{},.:-+eE0123456789 \n#";

/// One to four random mutations of `input`, splicing from `other` at times.
pub fn mutate(input: &[u8], other: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = v.len();
        match rng.random_range(0..9) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                v[i] = BYTES[rng.random_range(0..BYTES.len())];
            }
            2 if n > 1 => {
                let a = rng.random_range(0..n);
                let len = rng.random_range(1..=(n - a).min(64));
                v.drain(a..a + len);
            }
            3 if n > 1 => {
                let a = rng.random_range(0..n);
                let len = rng.random_range(1..=(n - a).min(64));
                let chunk = v[a..a + len].to_vec();
                let at = rng.random_range(0..=n);
                v.splice(at..at, chunk);
            }
            4 if n > 0 => v.truncate(rng.random_range(0..n)),
            5 => {
                let at = rng.random_range(0..=n);
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                v.splice(at..at, t.iter().copied());
            }
            6 | 7 => replace_number(&mut v, rng),
            8 if !other.is_empty() && n > 0 => {
                let a = rng.random_range(0..other.len());
                let len = rng.random_range(1..=(other.len() - a).min(256));
                let at = rng.random_range(0..n);
                let end = (at + rng.random_range(0..=len)).min(n);
                v.splice(at..end, other[a..a + len].iter().copied());
            }
            _ => {}
        }
    }
    v
}

/// Replaces one run of digits (with its sign, point and exponent) by a [`TOKENS`] value.
fn replace_number(v: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let starts: Vec<usize> = (0..v.len())
        .filter(|&i| v[i].is_ascii_digit() && (i == 0 || !v[i - 1].is_ascii_digit()))
        .collect();
    if starts.is_empty() {
        return;
    }
    let mut a = starts[rng.random_range(0..starts.len())];
    if a > 0 && v[a - 1] == b'-' {
        a -= 1;
    }
    let mut b = a + 1;
    while b < v.len() && (v[b].is_ascii_digit() || matches!(v[b], b'.' | b'e' | b'E' | b'-' | b'+'))
    {
        b += 1;
    }
    let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
    v.splice(a..b, t.iter().copied());
}
