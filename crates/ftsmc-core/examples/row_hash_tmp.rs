//! Prints a hash of every row's metrics (by name, the 25 metrics of the old engine) for a sweep.
use std::hash::{Hash, Hasher};
fn main() {
    let spec = "run = \"noisy_mass\"\ncontrollers = [\"ftsmc\", \"pid\"]\nsamples = 300\nseed = 7\n[set]\nt_end = 10.0\n[[axes]]\nname = \"m_c\"\nlhs = [0.6, 1.2]\n[[axes]]\nname = \"noise_amp\"\nvalues = [0.0, 0.001, 0.003]\n[[axes]]\nname = \"friction\"\nvalues = [\"karnopp\", \"sign\"]\n";
    let sweep = ftsmc_core::sweep::Sweep::from_toml(spec).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let rows = sweep.run_range(0, sweep.n_runs, &pool).unwrap();
    let names = ftsmc_core::Metrics::NAMES;
    let old = ["rms_e1","max_abs_e1","iae","ise","itae","rms_e1_pre","max_abs_e1_pre","iae_pre","ise_pre","itae_pre","rms_e1_post","max_abs_e1_post","iae_post","ise_post","itae_post","u_l2","u_max_abs","u_total_variation","sigma_entry","sigma_settle","sigma_settle_pre","s_settle","finite","t_final","samples"];
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for r in &rows {
        for n in old { let k = names.iter().position(|x| *x == n).unwrap(); r.metrics[k].to_bits().hash(&mut h); }
        r.step_ratio.to_bits().hash(&mut h);
    }
    println!("{} rows, hash {:016x}", rows.len(), h.finish());
}
