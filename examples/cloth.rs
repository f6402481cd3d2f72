//! The cloth-N benchmark scene (shared/scenes §1), headless.
//!
//! ```text
//! cargo run --release --example cloth -- --n 32 --steps 2000 --integrator symplectic-euler
//! ```
//!
//! Prints the scene's report: timing of the step loop alone (set-up and one
//! warm-up step on a throw-away copy are reported as `compile_s`), the
//! checksum `Σ(x + y + z)`, the coordinate sums and the bottom-left corner.

use clap::Parser;
use phasespace::prelude::*;
use phasespace::scenes::cloth::{self, Cloth};
use phasespace::sim::Threads;
use std::time::Instant;

/// Simulate the hanging cloth of shared/scenes §1.
#[derive(Parser)]
struct Args {
    /// Particles per side (N ≥ 3).
    #[arg(long, default_value_t = 32)]
    n: usize,
    /// Number of steps of dt = 1/2000 s.
    #[arg(long, default_value_t = cloth::STEPS)]
    steps: usize,
    /// Integrator name (one of: euler, midpoint, rk4, symplectic-euler, verlet, …).
    #[arg(long, default_value = "symplectic-euler")]
    integrator: String,
    /// Threads of the force evaluation: 1 for the calling thread only (the
    /// single-thread figure of the benchmark), 0 for all cores. The result
    /// is the same bits for every count.
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

fn main() {
    let args = Args::parse();
    if let Err(e) = run(&args) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let scene = Cloth::new(args.n)?;
    let mut integrator = phasespace::integrate::by_name(&args.integrator).ok_or_else(|| {
        format!(
            "unknown integrator `{}`; expected one of {}",
            args.integrator,
            phasespace::integrate::NAMES.join(", ")
        )
    })?;

    let setup = Instant::now();
    let mut sys = scene.system();
    sys.set_threads(match args.threads {
        0 => Threads::Current,
        1 => Threads::Single,
        n => Threads::Count(n),
    })?;
    let mut warm = sys.clone();
    integrator.step(&mut warm, cloth::DT)?;
    let compile_s = setup.elapsed().as_secs_f64();
    let mut integrator = phasespace::integrate::by_name(&args.integrator).expect("checked above");

    let start = Instant::now();
    integrator.run(&mut sys, cloth::DT, args.steps)?;
    let wall_s = start.elapsed().as_secs_f64();

    let steps = args.steps as f64;
    let sum = sys.positions().iter().fold(Vec3::zeros(), |acc, p| acc + p);
    let corner = sys.positions()[scene.corner()];
    println!(
        "scene: cloth-{} ({} particles, {} springs)",
        scene.n,
        sys.len(),
        scene.spring_count()
    );
    println!("integrator: {}", integrator.name());
    println!("threads: {:?}", sys.threads());
    println!("steps: {}", args.steps);
    println!("force evaluations: {}", sys.evaluations());
    println!("compile_s: {compile_s:.6}");
    println!("wall_s: {wall_s:.6}");
    println!("ms/step: {:.6}", 1e3 * wall_s / steps);
    println!("steps/s: {:.1}", steps / wall_s);
    println!(
        "springs/s: {:.4e}",
        scene.spring_count() as f64 * steps / wall_s
    );
    println!("checksum: {:.9}", cloth::checksum(&sys));
    println!("sumx: {:.9} sumy: {:.9} sumz: {:.9}", sum.x, sum.y, sum.z);
    println!("corner: {:.9} {:.9} {:.9}", corner.x, corner.y, corner.z);
    Ok(())
}
