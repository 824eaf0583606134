//! One FF solve (search + reference) per method: touchdowns from apexes over the study range,
//! targets over the reachable set. Criterion prints the medians.

use control::ff::{FfPlanner, Reach, SearchMethod};
use control::flight::touchdown_from_apex;
use control::stance::StanceState;
use control::{HopperConfig, ModelParams};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// (touchdown state, target apex) pairs: apexes 0.58–0.80 m, targets from 3 cm below to 5 cm
/// above, kept if reachable (an unreachable target costs a golden-section search for the nearest
/// apex instead, ≈ 80 solves: not the case a stance plans for).
fn cases(check: &FfPlanner) -> Vec<(StanceState, f64)> {
    let p = ModelParams::HOPPER_C;
    let mut out = Vec::new();
    for i in 0..12 {
        let apex = 0.58 + 0.02 * i as f64;
        let Ok(td) = touchdown_from_apex(&p, apex, 0.0) else {
            continue;
        };
        for dh in [-0.03, -0.01, 0.0, 0.02, 0.05] {
            let reached = check
                .plan(&td, 0.0, apex + dh)
                .is_ok_and(|plan| plan.reach == Reach::Reached);
            if reached {
                out.push((td, apex + dh));
            }
        }
    }
    out
}

fn bench_ff(c: &mut Criterion) {
    let cfg = HopperConfig::HOPPER_C;
    let Ok(check) = FfPlanner::new(&cfg.model, cfg.limits, SearchMethod::Bisection) else {
        return;
    };
    let cases = cases(&check);
    let mut group = c.benchmark_group("ff_solve");
    // The last: the drive's current loop in the stance solution (docs/model.md §5) at ODrive's
    // default bandwidth, from 0 A at touchdown, with the default table-guided search.
    let plain = |m| FfPlanner::new(&cfg.model, cfg.limits, m);
    for (name, planner) in [
        ("table_secant", plain(SearchMethod::Table)),
        ("scan_illinois", plain(SearchMethod::Illinois)),
        ("scan_bisection", plain(SearchMethod::Bisection)),
        (
            "table_secant_current_loop",
            plain(SearchMethod::Table).and_then(|f| f.with_current_loop(1000.0)),
        ),
    ] {
        let Ok(planner) = planner else {
            continue;
        };
        let mut i = 0usize;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (td, target) = &cases[i % cases.len()];
                i += 1;
                // Search, plus one reference evaluation so the plan's closed form is used.
                let plan = planner.plan(black_box(td), 0.0, black_box(*target));
                black_box(plan.map(|p| p.reference_at(0.05).derivatives[0]).ok())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_ff);
criterion_main!(benches);
