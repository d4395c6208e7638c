//! A recorder can stop a long run (how Ctrl-C reaches the loop), and asking
//! leaves the arithmetic of a run that keeps going untouched.

use ftsmc_core::simulate::{run_with, Recorder, Sample, Status, Trajectory, STOP_CHECK_STEPS};
use ftsmc_core::{ControllerKind, NoiseInput, PaperRun};

/// Records a trajectory and says stop at its `stop_at`-th question.
struct StopAfter {
    trajectory: Trajectory,
    asked: usize,
    stop_at: usize,
}

impl Recorder for StopAfter {
    fn record(&mut self, sample: &Sample) {
        self.trajectory.record(sample);
    }
    fn record_noise(&mut self, k: usize, n: [f64; 2]) {
        self.trajectory.record_noise(k, n);
    }
    fn keep_going(&mut self) -> bool {
        self.asked += 1;
        self.asked < self.stop_at
    }
}

fn long_run() -> ftsmc_core::Params {
    let mut p = PaperRun::NoisyMass.params();
    p.t_end = 3.5 * STOP_CHECK_STEPS as f64 * p.h; // three questions, then the end
    p
}

#[test]
fn a_recorder_that_says_stop_ends_the_run_at_that_step() {
    let p = long_run();
    let mut rec = StopAfter { trajectory: Trajectory::default(), asked: 0, stop_at: 2 };
    let (_, status) = run_with(&p, ControllerKind::Ftsmc, NoiseInput::Seeded { seed: 1, run: 0 }, &mut rec).unwrap();
    let t_stop = 2.0 * STOP_CHECK_STEPS as f64 * p.h;
    assert_eq!(status, Status::Stopped { t: t_stop });
    assert_eq!(rec.asked, 2);
    assert_eq!(rec.trajectory.t.len(), 2 * STOP_CHECK_STEPS, "samples 0 .. the stopping step, exclusive");
}

#[test]
fn being_asked_does_not_change_a_run() {
    let p = long_run();
    let mut asked = StopAfter { trajectory: Trajectory::default(), asked: 0, stop_at: usize::MAX };
    let mut plain = Trajectory::default();
    let noise = || NoiseInput::Seeded { seed: 1, run: 0 };
    let (m1, s1) = run_with(&p, ControllerKind::Ftsmc, noise(), &mut asked).unwrap();
    let (m2, s2) = run_with(&p, ControllerKind::Ftsmc, noise(), &mut plain).unwrap();
    assert_eq!(asked.asked, 3);
    assert_eq!((s1, s2), (Status::Completed, Status::Completed));
    assert_eq!(m1.values().map(f64::to_bits), m2.values().map(f64::to_bits));
    assert!(asked.trajectory == plain, "the trajectories differ");
}
