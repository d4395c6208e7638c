//! A single-thread FTSMC sweep for profilers (callgrind, perf):
//! `cargo run --release -p ftsmc-core --example profile_sweep -- 400 [noisy_mass|nominal|...] [ftsmc|pid|ftsmc,pid] ["name = value"]`.
fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(400);
    let run = std::env::args().nth(2).unwrap_or_else(|| "noisy_mass".into());
    let controller = std::env::args().nth(3).unwrap_or_else(|| "ftsmc".into());
    let controller = controller.split(',').map(|c| format!("\"{c}\"")).collect::<Vec<_>>().join(", ");
    // A fourth argument adds a `[set]` table, e.g. "noise_amp = 0.0".
    let set = std::env::args().nth(4).map(|s| format!("[set]\n{s}")).unwrap_or_default();
    let spec = format!(
        "run = \"{run}\"\ncontrollers = [{controller}]\nsamples = {n}\nseed = 1\n{set}\n[[axes]]\nname = \"m_c\"\nuniform = [0.6, 1.2]\n"
    );
    let sweep = ftsmc_core::sweep::Sweep::from_toml(&spec).expect("valid spec");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let t0 = std::time::Instant::now();
    let rows = sweep.run_range(0, sweep.n_runs, &pool).expect("no panic");
    let completed = rows.iter().filter(|r| r.status == ftsmc_core::sweep::RunStatus::Completed).count();
    eprintln!("{} runs in {:.3} s ({completed} completed)", rows.len(), t0.elapsed().as_secs_f64());
}
