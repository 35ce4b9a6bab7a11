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

/// A trial through the table of row states, as criterion's throughput of 2048 groups' trials (one chunk of
/// `simulate`'s work, the same groups every time), and the whole `simulate` of a million groups on one thread
/// (`simulate --groups 1000000 --seed 2 --threads 1` without the process around it).
fn per_trial_and_whole(c: &mut Criterion) {
    use criterion::Throughput;
    let config = Config::default();
    let mut worker = Worker::new(&config);
    let chunk = kaspar_teach::montecarlo::CHUNK_GROUPS;
    let mut count = Summary::new();
    for g in 0..chunk {
        worker.group(&config, 2, g, &mut count, None);
    }
    let mut group = c.benchmark_group("table of row states");
    group.throughput(Throughput::Elements(count.trials));
    group.bench_function("a trial (2048 groups' trials, per trial)", |b| {
        b.iter(|| {
            let mut summary = Summary::new();
            for g in 0..chunk {
                worker.group(&config, 2, g, &mut summary, None);
            }
            black_box(summary.trials)
        });
    });
    group.finish();
    let mut whole = c.benchmark_group("simulate");
    whole.sample_size(10);
    whole.bench_function("1 000 000 groups, seed 2, one thread", |b| {
        b.iter(|| {
            let progress = std::sync::atomic::AtomicU64::new(0);
            let s = kaspar_teach::montecarlo::simulate(&config, 1_000_000, 2, 1, &progress);
            black_box(s.trials)
        });
    });
    whole.finish();
}

criterion_group!(benches, choose_and_update, one_group, per_trial_and_whole);
criterion_main!(benches);
