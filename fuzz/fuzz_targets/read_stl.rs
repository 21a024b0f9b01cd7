//! Fuzz target: the STL reader must return `Ok` or `Err` for any bytes, never panic, and a mesh
//! it returns must be well-formed (indices in range, finite coordinates).
//!
//! Run: `cd fuzz && cargo +nightly fuzz run read_stl -- -max_total_time=300`
//! (seed corpus: `mkdir -p corpus/read_stl && cp ../fixtures/*.stl ../fixtures/ascii/*.stl
//! ../fixtures/bad/*.stl corpus/read_stl/`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mesh) = solidtex_stl::read_stl_bytes(data, "<fuzz>") {
        let n = mesh.positions.len();
        assert!(mesh.triangles.iter().flatten().all(|&v| (v as usize) < n));
        assert!(mesh.positions.iter().all(|p| p.is_finite()));
        assert!(n <= 3 * mesh.triangles.len());
    }
});
