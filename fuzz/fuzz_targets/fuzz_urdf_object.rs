//! cargo-fuzz target `fuzz_urdf_object`: the body is [`grasp_fuzz_checks::urdf_object`],
//! shared with the stable smoke test (tests/rust/fuzz_smoke.rs). A broken promise becomes a
//! panic, which libFuzzer reports as a crash, as it does any panic inside the library.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(violation) = grasp_fuzz_checks::urdf_object(data) {
        panic!("{violation}");
    }
});
