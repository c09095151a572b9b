//! Mutated native files (fixed seeds): the loader answers, never panics, and what it accepts
//! validates.

use super::*;

/// A small LCG, so that the mutations are the same on every run.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as usize
    }
}

/// The bounded, deterministic cousin of `fuzz/fuzz_targets/native.rs`: the
/// repository's scene files with bytes overwritten, inserted and cut at
/// pseudo-random places; the loader returns a scene or an error, never
/// panics, and what it accepts validates.
#[test]
fn mutated_native_files_never_panic() {
    let dir = common::workspace_dir().join("scenes");
    let tokens = [
        "",
        " ",
        "\n",
        "[",
        "]",
        "\"",
        "=",
        ",",
        "-",
        "1e400",
        "nan",
        "inf",
        "-1",
        "0",
        "99999999999",
        "[[objects]]\n",
        "[light_mesh]\n",
        "{",
        "}",
        "type = \"spot\"\n",
    ];
    let mut rng = Lcg(7);
    let mut accepted = 0;
    for name in ["base.toml", "showcase.toml"] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        for _ in 0..400 {
            let mut s = text.clone();
            for _ in 0..1 + rng.next() % 3 {
                let mut at = rng.next() % s.len().max(1);
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                let t = tokens[rng.next() % tokens.len()];
                match rng.next() % 3 {
                    0 => {
                        let mut end = (at + 1 + rng.next() % 8).min(s.len());
                        while !s.is_char_boundary(end) {
                            end -= 1;
                        }
                        s.replace_range(at..end, t);
                    }
                    1 => s.insert_str(at, t),
                    _ => s.truncate(at),
                }
            }
            let r = std::panic::catch_unwind(|| parse_toml(&s, "fuzz.toml"));
            match r {
                Err(_) => panic!("parse_toml panicked on:\n{s}"),
                Ok(Ok(scene)) => {
                    scene.validate().unwrap();
                    accepted += 1;
                }
                Ok(Err(_)) => {}
            }
        }
    }
    // Not vacuous: some mutations (in comments, numbers) still load.
    assert!(accepted > 20, "{accepted}");
}
