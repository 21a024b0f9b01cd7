//! Decimates one STL file and prints the report with CPU and wall seconds per phase, to iterate
//! on the decimator alone (save the pre-decimate mesh once with a pipeline without the decimate
//! stage).
//!
//! ```text
//! cargo run --release -p solidtex-decimate --example decimate_stl -- IN.stl [TOL] [--ratio R] [-o OUT.stl]
//! ```
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_decimate::{DecimateParams, decimate};
use solidtex_mesh::bench::{PhaseTimer, cpu_seconds};
use solidtex_mesh::check::{CheckParams, check};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args
        .first()
        .expect("usage: decimate_stl IN.stl [TOL] [--ratio R] [-o OUT.stl]");
    let tol: f32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.01);
    let out_path = args
        .iter()
        .position(|a| a == "-o")
        .and_then(|i| args.get(i + 1));
    let ratio: Option<f32> = args
        .iter()
        .position(|a| a == "--ratio")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok());
    let m = solidtex_stl::read_stl(Path::new(input)).expect("readable STL");
    let params = DecimateParams {
        target_ratio: ratio,
        ..DecimateParams::with_tolerance(tol)
    };
    let phases = PhaseTimer::default();
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let result = decimate(&m, &params, &phases);
    let (cpu, end) = (cpu_seconds() - c0, Instant::now());
    let wall = (end - t0).as_secs_f64();
    let split = phases.cpu_summary("decimate: ");
    let wall_split: String = phases
        .phases(end)
        .iter()
        .map(|(name, s)| format!(" {}={s:.2}", name.trim_start_matches("decimate: ")))
        .collect();
    match result {
        Ok((out, r)) => {
            let ready = check(&out, &CheckParams::default()).print_ready;
            let zmin_in = m.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
            let zmin_out = out.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
            println!(
                "{input}: {} -> {} tris ({:.1} %), Hausdorff {:.5} (in->out {:.5}, out->in {:.5}, bound {:.5}), print-ready {ready}, passes {}, z_min {zmin_in} -> {zmin_out}, CPU {cpu:.2} s, wall {wall:.2} s",
                r.triangles_in,
                r.triangles_out,
                100.0 * r.reduction,
                r.max_deviation,
                r.deviation_input_to_output,
                r.deviation_output_to_input,
                r.bound,
                r.attempts
            );
            println!(
                "  mode {:?}, collapses {}, rejected {:?}",
                r.mode, r.collapses, r.rejected
            );
            // In full, to compare two builds' measures (the line above rounds them).
            println!(
                "  deviations: max {:?}, rms {:?}, in->out {:?}, out->in {:?}",
                r.max_deviation,
                r.rms_deviation,
                r.deviation_input_to_output,
                r.deviation_output_to_input
            );
            println!("  phases (CPU s):{split}");
            println!("  phases (wall s):{wall_split}");
            if let Some(p) = out_path {
                solidtex_stl::write_stl(Path::new(p), &out, solidtex_stl::StlFormat::Binary)
                    .expect("write");
            }
        }
        Err(e) => println!("{input}: {e}; CPU {cpu:.2} s"),
    }
}
