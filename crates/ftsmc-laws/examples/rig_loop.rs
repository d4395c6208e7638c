//! The law on a rig, in Rust without std: the loop a firmware runs every 10 ms (here against
//! a recorded sine so that it runs on the host; `cargo run -p ftsmc-laws --example rig_loop`).
//! The README's Rust example is the body of `main`, verbatim.

use ftsmc_laws::controller::ControllerKind;
use ftsmc_laws::params::{AccelSource, Params};
use ftsmc_laws::step::{Controller, StepStatus};

fn read_encoder(k: u32) -> (f64, f64) {
    let t = f64::from(k) * 0.01;
    (0.02 * libm::sin(t), 0.02 * libm::cos(t)) // a stand-in for the rig's encoder
}

fn main() {
    // docs/model.md's defaults (the paper's gains), a larger chi, and no accelerometer on the rig:
    let gains = Params { chi: 5.0, accel: AccelSource::Model, ..Params::default() };
    let mut controller = Controller::new(ControllerKind::Ftsmc, &gains, 0.01).expect("gains in range");
    for k in 0..1000 {
        let (x1m, x2m) = read_encoder(k);
        let u = controller.step(f64::from(k) * 0.01, x1m, x2m, f64::NAN);
        if controller.last().status != StepStatus::Ok {
            break; // hold u and raise a flag: the step kept its state
        }
        let _ = u; // write u to the actuator
    }
    println!("after 10 s: z = {:.6e}, sigma = {:.6e}", controller.state(), controller.last().sigma);
}
