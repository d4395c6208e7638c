//! Fuzz the JSON sweep parser (the form Python sends) and the spec validation: any text must give a
//! checked sweep or an error, never a panic, and a checked sweep's runs must
//! all be configurable (axis values inside their parameters' ranges).
#![no_main]

use ftsmc_fuzz_support::exercise;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        exercise(ftsmc_core::sweep::Sweep::from_json(text));
    }
});
