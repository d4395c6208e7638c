//! The deployable law (`step::Controller`) and the plant alone (`HeldInputPlant`) reproduce
//! sampled-mode simulation bit for bit, for every law (docs/model.md §7.4).

use ftsmc_core::controller::ControllerKind;
use ftsmc_core::params::{Mode, PaperRun, Params};
use ftsmc_core::simulate::HeldInputPlant;
use ftsmc_core::step::{Controller, StepStatus};
use ftsmc_core::{simulate, NoiseInput};

fn sampled(control_period: f64) -> Params {
    let mut p = PaperRun::NoisyMass.params();
    p.mode = Mode::Sampled;
    p.t_end = 25.0;
    p.control_period = control_period;
    p
}

#[test]
fn replaying_the_measurements_gives_the_simulated_output() {
    for &law in ControllerKind::ALL {
        for control_period in [0.01, 0.03] {
            let p = sampled(control_period);
            let run = simulate(&p, law, NoiseInput::Seeded { seed: 9, run: 0 }).unwrap();
            let tr = &run.trajectory;
            let mut c = Controller::new(law, &p, p.sampled_period()).unwrap();
            let mut steps = 0;
            for n in (0..tr.t.len()).step_by(p.steps_per_control()) {
                let u = c.step(tr.t[n], tr.x1m[n], tr.x2m[n], tr.accel[n]);
                assert_eq!(c.last().status, StepStatus::Ok);
                assert_eq!(u.to_bits(), tr.u[n].to_bits(), "{law:?} at t = {}", tr.t[n]);
                assert_eq!(c.state().to_bits(), tr.z[n].to_bits(), "{law:?} state at t = {}", tr.t[n]);
                steps += 1;
            }
            assert!(steps > 800, "{steps}");
        }
    }
}

#[test]
fn a_loop_of_plant_and_controller_is_sampled_simulation() {
    for &law in ControllerKind::ALL {
        let p = sampled(0.02);
        let run = simulate(&p, law, NoiseInput::Seeded { seed: 4, run: 0 }).unwrap();
        let tr = &run.trajectory;
        let mut plant = HeldInputPlant::new(&p).unwrap();
        let mut c = Controller::new(law, &p, p.sampled_period()).unwrap();
        let n_steps = tr.t.len() - 1;
        let mut u = f64::NAN;
        for n in 0..=n_steps {
            let t = n as f64 * p.h;
            let [x1, x2] = plant.state();
            assert_eq!((x1.to_bits(), x2.to_bits()), (tr.x1[n].to_bits(), tr.x2[n].to_bits()), "{law:?} at t = {t}");
            if n % p.steps_per_control() == 0 {
                let k = ftsmc_core::params::sample_index(t, p.noise_period);
                let (x1m, x2m) = (x1 + tr.noise[k][0], x2 + tr.noise[k][1]);
                let accel = plant.acceleration(c.output(t, x1m, x2m));
                u = c.step(t, x1m, x2m, accel);
            }
            assert_eq!(u.to_bits(), tr.u[n].to_bits(), "{law:?} u at t = {t}");
            if n < n_steps {
                plant.step(u, p.h).unwrap();
            }
        }
        assert_eq!(plant.t(), n_steps as f64 * p.h);
    }
}
