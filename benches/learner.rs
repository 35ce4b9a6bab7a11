//! The learner's choose-and-update step (the inner loop of `simulate` and of every live trial), and one
//! whole simulated group session.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use kaspar_teach::config::Config;
use kaspar_teach::learner::{Learner, LearnerParams};
use kaspar_teach::montecarlo::Worker;
use kaspar_teach::rng::{Stream, stream};
use kaspar_teach::stats::Summary;

fn choose_and_update(c: &mut Criterion) {
    let mut learner = Learner::new(LearnerParams::study(), 3, 6);
    let mut rng = stream(1, 0, Stream::Choice);
    let mut t = 0usize;
    c.bench_function("learner choose+update (6 toys)", |b| {
        b.iter(|| {
            let s = t % 3;
            let choice = learner.choose(s, learner.all_actions(), &mut rng);
            let reward = if choice.action == s + 2 { 1.0 } else { -1.0 };
            learner.update(s, choice.action, reward, None);
            t += 1;
            if t.is_multiple_of(15) {
                learner.reset();
            }
            black_box(choice.entropy_bits)
        });
    });
}

/// One simulated group, side by side: through the table of row states (what `simulate` uses) and through
/// the learner itself (every trial's exp, ln and divisions, as before the table). Both play the same trials.
fn one_group(c: &mut Criterion) {
    let config = Config::default();
    for (name, mut worker) in [
        (
            "simulate one group (3 problems), table of row states",
            Worker::new(&config),
        ),
        (
            "simulate one group (3 problems), the learner itself",
            Worker::with_the_learner_only(&config),
        ),
    ] {
        let mut summary = Summary::new();
        let mut g = 0u64;
        c.bench_function(name, |b| {
            b.iter(|| {
                worker.group(&config, 1, g, &mut summary, None);
                g += 1;
            });
        });
        black_box(summary.trials);
    }
}

criterion_group!(benches, choose_and_update, one_group);
criterion_main!(benches);
