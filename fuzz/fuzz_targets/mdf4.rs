//! cargo-fuzz target: `axlediag::fuzzing::mdf4` on arbitrary bytes (see docs/hardening.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| axlediag::fuzzing::mdf4(data));
