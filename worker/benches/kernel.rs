//! `cargo bench -p robopt-worker`: the robust-cost kernel on paper:cubic-i
//! (one candidate: its command plan and 8 L8 corners with the torque
//! disturbance, 8 000 corner-steps), on each instruction set this processor
//! has, beside the scalar reference simulation of the same corners.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use robopt_protocol::{paper, Design};
use robopt_worker::disturbance::realisation;
use robopt_worker::planar::corners::corner_designs;
use robopt_worker::planar::lanes::{simulate_lanes_on, Isa, LaneArms, LaneNoise};
use robopt_worker::{simulate, Arm, CommandPlan, CostModel};

fn kernel(c: &mut Criterion) {
    let problem = paper::planar_case("paper:cubic-i").expect("a built-in case");
    let nominal = Design::new(0.43, 0.41, 2.2, 1.6);
    let steps = problem.steps();
    let mut group = c.benchmark_group("robust_cost_cubic_i");
    group.throughput(Throughput::Elements((8 * steps) as u64)); // corner-steps

    let mut model = CostModel::new(&robopt_protocol::Problem::Planar(problem.clone()), 1);
    let vector = nominal.to_array();
    let corners: Vec<usize> = (0..8).collect();
    let mut errors = [0.0; 8];
    group.bench_function("cost_model_full_l8", |b| {
        b.iter(|| {
            model
                .corner_errors(&vector, 0, &corners, &mut errors)
                .expect("reachable")
        })
    });

    let plan = CommandPlan::new(&problem, nominal).expect("reachable");
    let designs = corner_designs(nominal, problem.tolerance.as_array());
    let arms = LaneArms::new(&designs, &problem.simulation);
    let noise: Vec<Vec<[f64; 2]>> = (0..8).map(|r| realisation(1, r, 0, [0.01, 0.01], 0.8, steps)).collect();
    let lanes = LaneNoise::from_lanes(&std::array::from_fn::<_, 8, _>(|l| noise[l].as_slice()));
    for isa in Isa::available() {
        group.bench_with_input(BenchmarkId::new("lanes", isa.name()), &isa, |b, &isa| {
            b.iter(|| simulate_lanes_on(isa, &plan, &arms, Some(&lanes)))
        });
    }
    group.bench_function("scalar_reference", |b| {
        b.iter(|| {
            designs
                .iter()
                .zip(&noise)
                .map(|(d, n)| simulate(&plan, &Arm::new(*d, &problem.simulation), Some(n)).final_error_m)
                .sum::<f64>()
        })
    });
    group.finish();
}

criterion_group!(benches, kernel);
criterion_main!(benches);
