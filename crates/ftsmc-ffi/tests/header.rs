//! The committed header is the one cbindgen generates from `src/lib.rs` now.

#[test]
fn committed_header_is_the_generated_one() {
    let generated = std::fs::read_to_string(concat!(env!("OUT_DIR"), "/ftsmc.h")).unwrap();
    let committed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/include/ftsmc.h")).unwrap();
    assert!(
        generated == committed,
        "include/ftsmc.h is stale: copy {}/ftsmc.h over it (cargo build -p ftsmc-ffi regenerates it)",
        env!("OUT_DIR")
    );
}
