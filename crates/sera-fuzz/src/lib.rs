//! # sera-fuzz: fuzzing sera's readers on the stable toolchain
//!
//! cargo-fuzz needs a nightly compiler this project does not have, so this is a small
//! mutational fuzzer of its own: every input of a target's committed corpus
//! (`fuzz/corpus/TARGET/`) and regression set (`fuzz/regressions/TARGET/`) is mutated
//! ([`mutate`]) and run through the target ([`targets`]) under `catch_unwind`, with a
//! watchdog thread that records an input running longer than [`HANG_S`]. A panic or hang is
//! written to `fuzz/crashes/TARGET/` with its message; once fixed it moves to
//! `fuzz/regressions/TARGET/`, which the tests replay. It has no coverage feedback: it
//! finds what random structure-aware mutation of real files finds.

pub mod mutate;
pub mod targets;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use targets::{target, Target, TARGETS};

/// An input running longer than this is a hang (s).
pub const HANG_S: u64 = 20;

/// What a run found.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Report {
    /// The target.
    pub target: String,
    /// Inputs run.
    pub execs: u64,
    /// Seconds.
    pub seconds: f64,
    /// Corpus and regression inputs it started from.
    pub seeds: usize,
    /// Inputs that panicked (written to `fuzz/crashes/TARGET/`).
    pub crashes: Vec<String>,
    /// The slowest input (ms).
    pub slowest_ms: f64,
}

/// Every file in `dir` (sorted), or none.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.is_file() && p.extension().is_none_or(|x| x != "txt"))
                .filter_map(|p| std::fs::read(&p).ok().map(|b| (p, b)))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The seeds of `target`: its corpus, then its regressions.
pub fn seeds(target: &Target) -> Vec<(PathBuf, Vec<u8>)> {
    let d = targets::fuzz_dir();
    let mut v = files(&d.join("corpus").join(target.name));
    v.extend(files(&d.join("regressions").join(target.name)));
    v
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The panic message of the last panic on this process (the hook records it instead of
/// printing: a fuzzer panics thousands of times).
static LAST_PANIC: Mutex<String> = Mutex::new(String::new());

/// The panic hook before [`quiet_panics`], put back by [`Quiet::drop`].
type Hook = Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send + 'static>;

/// Panics are recorded, not printed, while this lives.
struct Quiet(Option<Hook>);

impl Drop for Quiet {
    fn drop(&mut self) {
        if let Some(h) = self.0.take() {
            std::panic::set_hook(h);
        }
    }
}

fn quiet_panics() -> Quiet {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut m) = LAST_PANIC.lock() {
            *m = format!("{info}");
        }
    }));
    Quiet(Some(previous))
}

fn save(target: &str, kind: &str, data: &[u8], message: &str) -> PathBuf {
    let dir = targets::fuzz_dir().join("crashes").join(target);
    let _ = std::fs::create_dir_all(&dir);
    let p = dir.join(format!("{kind}-{:016x}", fnv(data)));
    let _ = std::fs::write(&p, data);
    let _ = std::fs::write(p.with_extension("txt"), message);
    p
}

/// Runs `data` through `target` in `scratch`: `Err(message)` when it panicked.
pub fn run_one(target: &Target, data: &[u8], scratch: &Path) -> Result<(), String> {
    if let Ok(mut m) = LAST_PANIC.lock() {
        m.clear();
    }
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (target.run)(data, scratch))).map_err(
        |payload| {
            // The hook's line has the location; the payload, the message.
            let hooked = LAST_PANIC.lock().map(|m| m.clone()).unwrap_or_default();
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            if hooked.is_empty() {
                message
            } else {
                hooked
            }
        },
    )
}

fn scratch_dir(target: &Target) -> PathBuf {
    static RUN: AtomicU64 = AtomicU64::new(0);
    let k = RUN.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!(
        "sera-fuzz-{}-{k}-{}",
        std::process::id(),
        target.name
    ));
    let _ = std::fs::create_dir_all(&d);
    d
}

/// Runs every seed of `target` unmutated: the panics, by file (the regression check).
pub fn replay(target: &Target) -> Vec<(PathBuf, String)> {
    let _quiet = quiet_panics();
    let dir = scratch_dir(target);
    let out = seeds(target)
        .into_iter()
        .filter_map(|(p, data)| run_one(target, &data, &dir).err().map(|m| (p, m)))
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    out
}

/// Fuzzes `target` for `seconds` (or `max_execs` inputs, whichever ends first) from `seed`.
/// Panics are saved as they are found; a hang is saved by the watchdog, which then ends
/// the process with status 4.
pub fn fuzz(target: &'static Target, seconds: f64, max_execs: u64, seed: u64) -> Report {
    let _quiet = quiet_panics();
    let corpus = seeds(target);
    let dir = scratch_dir(target);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t0 = Instant::now();
    let started_ms = Arc::new(AtomicU64::new(u64::MAX));
    let current = Arc::new(Mutex::new(Vec::<u8>::new()));
    let done = Arc::new(AtomicBool::new(false));
    {
        let (started_ms, current, done) = (started_ms.clone(), current.clone(), done.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                let s = started_ms.load(Ordering::Relaxed);
                let now = t0.elapsed().as_millis() as u64;
                if s != u64::MAX && now.saturating_sub(s) > HANG_S * 1000 {
                    let data = current.lock().map(|d| d.clone()).unwrap_or_default();
                    let p = save(target.name, "hang", &data, &format!("ran over {HANG_S} s"));
                    eprintln!(
                        "sera-fuzz: {}: hang, input saved to {}",
                        target.name,
                        p.display()
                    );
                    std::process::exit(4);
                }
            }
        });
    }
    let mut report = Report {
        target: target.name.into(),
        seeds: corpus.len(),
        ..Report::default()
    };
    if corpus.is_empty() {
        done.store(true, Ordering::Relaxed);
        return report;
    }
    while t0.elapsed().as_secs_f64() < seconds && report.execs < max_execs {
        let a = &corpus[rng.random_range(0..corpus.len())].1;
        let b = &corpus[rng.random_range(0..corpus.len())].1;
        let data = if rng.random_range(0..16) == 0 {
            a.clone()
        } else {
            mutate::mutate(a, b, &mut rng)
        };
        if let Ok(mut c) = current.lock() {
            c.clone_from(&data);
        }
        let t = Instant::now();
        started_ms.store(t0.elapsed().as_millis() as u64, Ordering::Relaxed);
        let result = run_one(target, &data, &dir);
        started_ms.store(u64::MAX, Ordering::Relaxed);
        report.slowest_ms = report.slowest_ms.max(t.elapsed().as_secs_f64() * 1e3);
        report.execs += 1;
        if let Err(message) = result {
            let p = save(target.name, "crash", &data, &message);
            eprintln!(
                "sera-fuzz: {}: panic ({message}), input saved to {}",
                target.name,
                p.display()
            );
            report.crashes.push(p.display().to_string());
        }
    }
    done.store(true, Ordering::Relaxed);
    report.seconds = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    report
}
