//! Property tests of every loader: model and checkpoint files, TOML configurations, the states
//! CSV. Random bytes and random mutations of valid files (flipped bytes, truncation, shape and
//! dtype edits, huge header sizes, edited numbers) must load or give a typed error, never
//! panic, and never ask for more memory at once than a bound proportional to the input.
//!
//! Each property runs a fixed number of seeded cases in CI; `AUV_DGM_FUZZ_SECONDS=N` runs each
//! for about N seconds instead (`scripts/fuzz_loaders.sh N`). A failure prints the seed of its
//! case, so it can be replayed with `AUV_DGM_FUZZ_SEED=S`.

use auv_dgm::checkpoint;
use auv_dgm::config::{Config, Preset};
use auv_dgm::control::states_csv::parse_initial_states;
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::net::DgmNet;
use auv_dgm::train::adam::AdamState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::time::{Duration, Instant};

/// The system allocator, recording the largest single request of the thread that armed it.
struct Watch;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; the bookkeeping allocates nothing.
unsafe impl GlobalAlloc for Watch {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }
}

fn note(size: usize) {
    let _ = ARMED.try_with(|a| {
        if a.get() {
            let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
        }
    });
}

#[global_allocator]
static ALLOCATOR: Watch = Watch;

/// Runs `load` on `input` and returns the largest single allocation it made.
fn largest_allocation(load: impl FnOnce()) -> usize {
    LARGEST.with(|l| l.set(0));
    ARMED.with(|a| a.set(true));
    load();
    ARMED.with(|a| a.set(false));
    LARGEST.with(|l| l.get())
}

/// The most a loader may ask for at once for an input of `n` bytes: a network in f64 from f32
/// tensors (twice the bytes) and a few copies, plus a constant.
fn bound(n: usize) -> usize {
    16 * n + (16 << 20)
}

/// Runs `case(seed, rng)` for the CI count of cases, or for `AUV_DGM_FUZZ_SECONDS`; a panic
/// names its seed.
fn property(name: &str, ci_cases: u64, mut case: impl FnMut(&mut ChaCha8Rng)) {
    let budget = std::env::var("AUV_DGM_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .map(Duration::from_secs);
    let only = std::env::var("AUV_DGM_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse::<u64>().ok());
    let t = Instant::now();
    let mut seed = only.unwrap_or(0);
    loop {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0000);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| case(&mut rng)));
        if r.is_err() {
            panic!("{name}: case {seed} panicked (replay with AUV_DGM_FUZZ_SEED={seed})");
        }
        seed += 1;
        let done = match (only, budget) {
            (Some(_), _) => true,
            (None, Some(b)) => t.elapsed() >= b,
            (None, None) => seed >= ci_cases,
        };
        if done {
            break;
        }
    }
    println!(
        "{name}: {} cases in {:.1} s",
        seed - only.unwrap_or(0),
        t.elapsed().as_secs_f64()
    );
}

/// One random mutation of `bytes`: flipped bytes, a truncation, an inserted run, a random
/// header size, or a duplicated part.
fn mutate(bytes: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..rng.gen_range(1..4) {
        if b.is_empty() {
            b.push(rng.r#gen());
            continue;
        }
        match rng.gen_range(0..6) {
            0 => {
                for _ in 0..rng.gen_range(1..9) {
                    let i = rng.gen_range(0..b.len());
                    b[i] ^= 1 << rng.gen_range(0..8);
                }
            }
            1 => b.truncate(rng.gen_range(0..b.len())),
            2 => {
                let i = rng.gen_range(0..=b.len());
                let run: Vec<u8> = (0..rng.gen_range(1..64)).map(|_| rng.r#gen()).collect();
                b.splice(i..i, run);
            }
            3 if b.len() >= 8 => {
                let huge: u64 = match rng.gen_range(0..3) {
                    0 => rng.r#gen(),
                    1 => u64::MAX - rng.gen_range(0..16),
                    _ => rng.gen_range(0..(b.len() as u64 * 2)),
                };
                b[..8].copy_from_slice(&huge.to_le_bytes());
            }
            _ => {
                let i = rng.gen_range(0..b.len());
                let j = rng.gen_range(i..=b.len());
                let part = b[i..j].to_vec();
                b.extend(part);
            }
        }
    }
    b
}

/// Edits of the text parts of a file: a number replaced by a hostile one, a dtype or a name
/// replaced.
fn edit_text(text: &str, rng: &mut ChaCha8Rng) -> String {
    const NUMBERS: [&str; 10] = [
        "0",
        "-1",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "99999999999999999999",
        "4096",
        "18446744073709551615",
        "0.5",
    ];
    const WORDS: [&str; 8] = ["F16", "I64", "BOOL", "F64", "F32", "U8", "shape", "\"\""];
    let positions: Vec<usize> = text
        .char_indices()
        .filter(|(_, c)| c.is_ascii_digit())
        .map(|(i, _)| i)
        .collect();
    let mut t = text.to_string();
    if rng.gen_bool(0.7) && !positions.is_empty() {
        let i = positions[rng.gen_range(0..positions.len())];
        let j = t[i..]
            .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
            .map_or(t.len(), |k| i + k);
        t.replace_range(i..j, NUMBERS[rng.gen_range(0..NUMBERS.len())]);
    } else {
        for w in ["F32", "F64", "shape"] {
            if rng.gen_bool(0.5)
                && let Some(i) = t.find(w)
            {
                t.replace_range(i..i + w.len(), WORDS[rng.gen_range(0..WORDS.len())]);
            }
        }
    }
    t
}

fn valid_model_bytes(with_adam: bool) -> Vec<u8> {
    let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Current);
    cfg.network.width = 5;
    cfg.network.layers = 2;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let net: DgmNet<f32> = DgmNet::glorot(cfg.architecture(), &mut rng);
    let dir = std::env::temp_dir().join(format!("auv_fuzz_{}_{with_adam}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("model.safetensors");
    let adam = AdamState::<f32>::zeros(net.params.len());
    checkpoint::save(&p, &net, &cfg, 7, 1.5, with_adam.then_some(&adam)).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    bytes
}

/// The watch sees a large request (so the bounds below are real).
#[test]
fn the_allocation_watch_sees_large_requests() {
    let big = largest_allocation(|| {
        std::hint::black_box(vec![0u8; 64 << 20]);
    });
    assert!(big >= 64 << 20, "{big}");
    assert!(big > bound(1 << 20));
}

#[test]
fn model_and_checkpoint_files_load_or_fail_with_an_error() {
    let origin = Path::new("fuzz.safetensors");
    let valid = [valid_model_bytes(false), valid_model_bytes(true)];
    for v in &valid {
        checkpoint::load_bytes(v, origin).expect("the valid files load");
    }
    let authors = auv_dgm::reference::dir().join("authors_dgm_swirl.safetensors");
    let authors = std::fs::read(authors).unwrap();
    thread_local! {
        static LOADED: Cell<u64> = const { Cell::new(0) };
    }
    property("model files", 30_000, |rng| {
        let input = match rng.gen_range(0..10) {
            0 => (0..rng.gen_range(0..512)).map(|_| rng.r#gen()).collect(),
            1 => mutate(&authors, rng),
            2..=5 => mutate(&valid[rng.gen_range(0..2)], rng),
            _ => {
                // Edits inside the JSON header: shapes, dtypes, metadata numbers.
                let v = &valid[rng.gen_range(0..2)];
                let n = u64::from_le_bytes(v[..8].try_into().unwrap()) as usize;
                let header = String::from_utf8_lossy(&v[8..8 + n]).to_string();
                let edited = edit_text(&header, rng);
                let mut b = (edited.len() as u64).to_le_bytes().to_vec();
                b.extend(edited.as_bytes());
                b.extend(&v[8 + n..]);
                b
            }
        };
        let largest = largest_allocation(|| {
            if checkpoint::load_bytes(&input, origin).is_ok() {
                LOADED.with(|l| l.set(l.get() + 1));
            }
        });
        assert!(
            largest <= bound(input.len()),
            "{largest} bytes asked for at once for a {}-byte file",
            input.len()
        );
    });
    // Some mutations keep the file valid (a flipped bit in a weight): the loads are exercised
    // beyond their first check.
    assert!(LOADED.with(|l| l.get()) > 0);
}

#[test]
fn configurations_load_or_fail_with_an_error() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let mut tiny = base.clone();
    tiny.sampling.trajectory_fraction = 0.2;
    tiny.training.cost_gain_ramp = Some(auv_dgm::config::GainRamp {
        from: 1.0,
        steps: 10,
    });
    let valid = tiny.to_toml();
    Config::overlay_str(&base, &valid, Path::new("c.toml")).expect("the valid text loads");
    property("configurations", 30_000, |rng| {
        let text = match rng.gen_range(0..4) {
            0 => String::from_utf8_lossy(&mutate(valid.as_bytes(), rng)).to_string(),
            _ => edit_text(&valid, rng),
        };
        let largest = largest_allocation(|| {
            let _ = Config::overlay_str(&base, &text, Path::new("c.toml"));
            let _ = Config::from_toml(&text, Path::new("c.toml"));
        });
        assert!(largest <= bound(text.len()), "{largest} bytes for {text}");
    });
}

#[test]
fn states_files_load_or_fail_with_an_error() {
    let valid = auv_dgm::reference::INITIAL_STATES_CSV;
    parse_initial_states(valid, Path::new("s.csv")).expect("the valid file loads");
    property("states files", 30_000, |rng| {
        let text = match rng.gen_range(0..3) {
            0 => String::from_utf8_lossy(&mutate(valid.as_bytes(), rng)).to_string(),
            _ => edit_text(valid, rng),
        };
        let largest = largest_allocation(|| {
            if let Ok(states) = parse_initial_states(&text, Path::new("s.csv")) {
                assert!(states.iter().flatten().all(|v| v.is_finite()));
            }
        });
        assert!(largest <= bound(text.len()), "{largest} bytes");
    });
}
