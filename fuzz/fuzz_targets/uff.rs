//! cargo-fuzz target: `axlediag::fuzzing::uff` on arbitrary bytes (see docs/hardening.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| axlediag::fuzzing::uff(data));
