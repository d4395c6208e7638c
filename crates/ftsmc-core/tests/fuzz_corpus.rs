//! Replays the fuzz seeds and every input the fuzzer once crashed on
//! (`fuzz/seeds`, `fuzz/regressions`) through the fuzz targets' invariant, so
//! CI keeps them fixed without a nightly toolchain (see `fuzz/README.md`).

use std::path::Path;

use ftsmc_core::sweep::Sweep;

#[path = "../../../fuzz/src/lib.rs"]
mod support;

fn replay(dir: &str, parse: fn(&str) -> Result<Sweep, ftsmc_core::Error>) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut n = 0;
    for sub in ["seeds", "regressions"] {
        let Ok(entries) = std::fs::read_dir(root.join(sub).join(dir)) else { continue };
        for entry in entries {
            let bytes = std::fs::read(entry.unwrap().path()).unwrap();
            if let Ok(text) = std::str::from_utf8(&bytes) {
                support::exercise(parse(text));
                n += 1;
            }
        }
    }
    n
}

#[test]
fn toml_seeds_and_regressions_hold() {
    assert!(replay("sweep_toml", Sweep::from_toml) >= 7);
}

#[test]
fn json_seeds_and_regressions_hold() {
    assert!(replay("sweep_json", Sweep::from_json) >= 7);
}
