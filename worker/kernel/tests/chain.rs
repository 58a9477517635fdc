//! The kernel through its public API: the scalar dynamics (identities of
//! physics: ID then FD, the mass matrix, energy), kinematics, the command
//! plan and the simulations on every instruction set, each lane with the
//! bits of the one-lane path. (Integration tests link the release library
//! instead of compiling the kernel's instances a second time.)

use rand::{RngExt, SeedableRng};
use robopt_kernel::kinematics::IK_TOLERANCE;
use robopt_kernel::*;

/// Every number of an outcome, as bits (NaN included).
fn bits(o: &Outcome) -> Vec<u64> {
    let mut b: Vec<u64> = o.final_q().iter().chain(o.final_qd()).map(|x| x.to_bits()).collect();
    b.extend(o.final_position.map(f64::to_bits));
    b.push(o.final_error_m.to_bits());
    b.extend([o.path_rms_m, o.path_max_m].map(|x| x.map_or(u64::MAX, f64::to_bits)));
    b
}

#[path = "../src/testing.rs"]
mod testing;
use testing::random_chain;

// ---- dynamics
fn random_state(rng: &mut impl rand::Rng, n: usize) -> [Vec<f64>; 3] {
    std::array::from_fn(|_| (0..n).map(|_| rng.random_range(-2.0..2.0)).collect())
}

#[test]
fn the_mass_matrix_is_symmetric_positive_definite() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    for n in 1..=7 {
        for _ in 0..20 {
            let chain = random_chain(&mut rng, n);
            let [q, _, _] = random_state(&mut rng, n);
            let m = mass_matrix(&chain, &q).unwrap();
            assert_eq!(m, m.transpose(), "n {n}");
            let eigen = m.clone().symmetric_eigen();
            assert!(eigen.eigenvalues.min() > 0.0, "n {n}: {}", eigen.eigenvalues);
        }
    }
}

#[test]
fn the_mass_matrix_is_the_inverse_dynamics_of_unit_accelerations() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
    for n in 1..=7 {
        let chain = random_chain(&mut rng, n);
        let [q, qd, _] = random_state(&mut rng, n);
        let m = mass_matrix(&chain, &q).unwrap();
        let zero = vec![0.0; n];
        let bias = inverse_dynamics(&chain, &q, &qd, &zero).unwrap();
        for c in 0..n {
            let mut unit = zero.clone();
            unit[c] = 1.0;
            let tau = inverse_dynamics(&chain, &q, &qd, &unit).unwrap();
            for r in 0..n {
                let column = tau[r] - bias[r];
                assert!((column - m[(r, c)]).abs() < 1e-12 * (1.0 + m.amax()), "n {n} ({r},{c})");
            }
        }
    }
}

#[test]
fn inverse_then_forward_dynamics_returns_the_acceleration_by_both_algorithms() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    for n in 1..=7 {
        for _ in 0..20 {
            let chain = random_chain(&mut rng, n);
            let [q, qd, qdd] = random_state(&mut rng, n);
            let tau = inverse_dynamics(&chain, &q, &qd, &qdd).unwrap();
            let cond = {
                let e = mass_matrix(&chain, &q).unwrap().symmetric_eigen().eigenvalues;
                e.max() / e.min()
            };
            for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
                let back = forward_dynamics(&chain, algorithm, &q, &qd, &tau).unwrap();
                for j in 0..n {
                    assert!(
                        (back[j] - qdd[j]).abs() <= 1e-14 * cond * (1.0 + qdd[j].abs()),
                        "{algorithm:?} n {n} joint {j}: {} vs {} (cond {cond:e})",
                        back[j],
                        qdd[j]
                    );
                }
            }
        }
    }
}

/// Along any motion `d(T+V)/dt = q̇ᵀ(τ − B q̇)`: integrated with a fine
/// RK4 under a constant torque, the energy change equals the work of τ
/// less the friction losses.
#[test]
fn energy_changes_by_the_work_of_torque_less_friction() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
    for n in [1, 2, 3, 5, 7] {
        let mut chain = random_chain(&mut rng, n);
        for link in chain.links_mut() {
            link.friction = rng.random_range(0.0..0.5);
        }
        let [q0, qd0, tau] = random_state(&mut rng, n);
        let tau: Vec<f64> = tau.iter().map(|t| t * 0.5).collect();
        let f = |q: &[f64], qd: &[f64]| forward_dynamics(&chain, FdAlgorithm::Aba, q, qd, &tau).unwrap();
        let power = |qd: &[f64]| {
            (0..n)
                .map(|j| qd[j] * tau[j] - chain.links()[j].friction * qd[j] * qd[j])
                .sum::<f64>()
        };
        let axpy = |x: &[f64], a: f64, y: &[f64]| x.iter().zip(y).map(|(x, y)| x + a * y).collect::<Vec<f64>>();
        let (mut q, mut qd) = (q0.clone(), qd0.clone());
        let e0 = energy(&chain, &q, &qd).unwrap();
        let (dt, steps) = (2e-5, 2500);
        let mut work = 0.0;
        for _ in 0..steps {
            let p0 = power(&qd);
            let k1v = f(&q, &qd);
            let k1q = qd.clone();
            let (q2, v2) = (axpy(&q, 0.5 * dt, &k1q), axpy(&qd, 0.5 * dt, &k1v));
            let k2v = f(&q2, &v2);
            let (q3, v3) = (axpy(&q, 0.5 * dt, &v2), axpy(&qd, 0.5 * dt, &k2v));
            let k3v = f(&q3, &v3);
            let (q4, v4) = (axpy(&q, dt, &v3), axpy(&qd, dt, &k3v));
            let k4v = f(&q4, &v4);
            for j in 0..n {
                q[j] += dt / 6.0 * (k1q[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
                qd[j] += dt / 6.0 * (k1v[j] + 2.0 * k2v[j] + 2.0 * k3v[j] + k4v[j]);
            }
            work += 0.5 * dt * (p0 + power(&qd));
        }
        let change = energy(&chain, &q, &qd).unwrap() - e0;
        assert!(
            (change - work).abs() <= 1e-6 * (1.0 + work.abs() + e0.abs()),
            "n {n}: ΔE = {change}, work = {work}"
        );
    }
}

// ---- kinematics
#[test]
fn the_jacobian_is_the_derivative_of_the_tool_position() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for n in 1..=7 {
        let chain = random_chain(&mut rng, n);
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let j = jacobian(&chain, &q).unwrap();
        let h = 1e-6;
        for i in 0..n {
            let (mut plus, mut minus) = (q.clone(), q.clone());
            plus[i] += h;
            minus[i] -= h;
            let p = forward_kinematics(&chain, &plus).unwrap();
            let m = forward_kinematics(&chain, &minus).unwrap();
            for r in 0..3 {
                let fd = (p[r] - m[r]) / (2.0 * h);
                assert!(
                    (fd - j[(r, i)]).abs() < 1e-8,
                    "n {n} column {i} row {r}: {fd} vs {}",
                    j[(r, i)]
                );
            }
        }
    }
}

#[test]
fn the_tool_position_is_the_product_of_the_dh_matrices() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    for n in 1..=7 {
        let chain = random_chain(&mut rng, n);
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let mut t = nalgebra::Matrix4::<f64>::identity();
        for (link, qi) in chain.links().iter().zip(&q) {
            let (c, s) = ((qi + link.theta).cos(), (qi + link.theta).sin());
            let (ca, sa) = (link.alpha.cos(), link.alpha.sin());
            #[rustfmt::skip]
            let a = nalgebra::Matrix4::new(
                c, -s * ca, s * sa, link.a * c,
                s, c * ca, -c * sa, link.a * s,
                0.0, sa, ca, link.d,
                0.0, 0.0, 0.0, 1.0,
            );
            t *= a;
        }
        let want = t * nalgebra::Vector4::new(chain.tool[0], chain.tool[1], chain.tool[2], 1.0);
        let got = forward_kinematics(&chain, &q).unwrap();
        for r in 0..3 {
            assert!((got[r] - want[r]).abs() < 1e-14, "n {n}: {got:?} vs {want}");
        }
    }
}

#[test]
fn inverse_kinematics_reaches_a_reachable_point_and_refuses_a_far_one() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for n in 3..=7 {
        let chain = random_chain(&mut rng, n);
        let goal: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let target = forward_kinematics(&chain, &goal).unwrap();
        let seed: Vec<f64> = goal.iter().map(|g| g + rng.random_range(-0.2..0.2)).collect();
        let solution = inverse_kinematics(&chain, target, &seed).unwrap();
        assert!(solution.residual_m <= IK_TOLERANCE);
        let back = forward_kinematics(&chain, &solution.q).unwrap();
        assert!(distance(back, target) <= IK_TOLERANCE);
        let far = inverse_kinematics(&chain, [10.0, 0.0, 0.0], &seed).unwrap_err();
        assert!(
            matches!(far, IkError::Unreachable { residual_m } if residual_m > 5.0),
            "{far}"
        );
    }
}

#[test]
fn a_seed_on_the_target_takes_no_update() {
    let chain = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(10), 3);
    let q = [0.3, -0.2, 0.5];
    let solution = inverse_kinematics(&chain, forward_kinematics(&chain, &q).unwrap(), &q).unwrap();
    assert_eq!((solution.iterations, solution.q.as_slice()), (0, &q[..]));
}

// ---- plan
fn task(n: usize) -> ChainTask {
    ChainTask {
        trajectory: TimeLaw::Cubic,
        duration_s: 0.0133,
        endpoints: Endpoints::Joint {
            start_q: (0..n).map(|j| 0.1 * j as f64).collect(),
            destination_q: (0..n).map(|j| 0.5 - 0.2 * j as f64).collect(),
        },
    }
}

#[test]
fn the_commanded_torque_is_the_nominal_inverse_dynamics_at_each_step_on_every_isa() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    for n in 1..=7 {
        let mut nominal = random_chain(&mut rng, n);
        for link in nominal.links_mut() {
            link.friction = rng.random_range(0.0..1.0);
        }
        let plan = Plan::new(&nominal, &task(n), 0.001).unwrap();
        assert_eq!(plan.steps(), 13);
        for k in 0..plan.steps() {
            let t = k as f64 * plan.dt;
            let [q, qd, qdd]: [Vec<f64>; 3] = std::array::from_fn(|v| (0..n).map(|j| plan.sample(t, j)[v]).collect());
            let want = inverse_dynamics(&nominal, &q, &qd, &qdd).unwrap();
            assert_eq!(
                &plan.commanded_torque()[k * n..(k + 1) * n],
                want.as_slice(),
                "n {n} step {k}"
            );
        }
        for isa in Isa::available() {
            assert_eq!(
                Plan::new_on(isa, &nominal, &task(n), 0.001, Scheme::default()).unwrap(),
                plan,
                "{isa:?}"
            );
        }
    }
}

#[test]
fn a_joint_space_task_wants_the_nominal_tool_point_at_its_destination() {
    let nominal = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(42), 4);
    // A duration of whole steps, so that t_N = Tg.
    let task = ChainTask {
        duration_s: 0.013,
        ..task(4)
    };
    let plan = Plan::new(&nominal, &task, 0.001).unwrap();
    let Endpoints::Joint { destination_q, .. } = &task.endpoints else {
        unreachable!()
    };
    assert_eq!(plan.desired_point, forward_kinematics(&nominal, destination_q).unwrap());
    assert_eq!(plan.configurations().count(), plan.steps() + 1);
    let last = plan.configurations().last().unwrap();
    for (a, b) in last.iter().zip(destination_q) {
        assert!((a - b).abs() < 1e-15);
    }
}

#[test]
fn an_unreachable_or_malformed_task_has_no_plan() {
    let nominal = random_chain(&mut rand_chacha::ChaCha8Rng::seed_from_u64(43), 3);
    let far = ChainTask {
        trajectory: TimeLaw::Quintic,
        duration_s: 1.0,
        endpoints: Endpoints::Cartesian {
            start: [9.0, 0.0, 0.0],
            destination: [0.1, 0.0, 0.0],
            ik_seed: vec![],
        },
    };
    let e = Plan::new(&nominal, &far, 0.001).unwrap_err();
    assert!(matches!(e, PlanError::Unreachable { label: "start", .. }), "{e}");
    assert!(matches!(
        Plan::new(&nominal, &task(3), 0.0),
        Err(PlanError::Time { field: "dt", .. })
    ));
    assert!(matches!(Plan::new(&nominal, &task(2), 0.001), Err(PlanError::Chain(_))));
}

// ---- simulate
fn joint_task(rng: &mut impl rand::Rng, n: usize, duration_s: f64) -> ChainTask {
    let mut q = || (0..n).map(|_| rng.random_range(-1.5..1.5)).collect::<Vec<f64>>();
    ChainTask {
        trajectory: TimeLaw::Quintic,
        duration_s,
        endpoints: Endpoints::Joint {
            start_q: q(),
            destination_q: q(),
        },
    }
}

/// 11 runs (a full batch and a padded one) of random corners of a
/// random chain with friction.
fn setup(rng: &mut impl rand::Rng, n: usize) -> (Plan, Vec<Chain>, Vec<Vec<f64>>) {
    let mut nominal = random_chain(rng, n);
    for link in nominal.links_mut() {
        link.friction = rng.random_range(0.0..0.3);
    }
    let plan = Plan::new(&nominal, &joint_task(rng, n, 0.15), 0.001).unwrap();
    let runs: Vec<Chain> = (0..11)
        .map(|_| {
            let mut run = nominal;
            for link in run.links_mut() {
                link.a += rng.random_range(-1e-4..1e-4);
                link.m += rng.random_range(-1e-3..1e-3);
                link.alpha += rng.random_range(-1e-4..1e-4);
            }
            run
        })
        .collect();
    let noise = (0..runs.len())
        .map(|_| (0..plan.steps() * n).map(|_| rng.random_range(-0.02..0.02)).collect())
        .collect();
    (plan, runs, noise)
}

#[test]
fn every_lane_has_the_bits_of_the_scalar_path_on_every_isa() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    for n in 1..=7 {
        let (plan, runs, noise) = setup(&mut rng, n);
        let mut lanes_noise = RunNoise::new(runs.len(), plan.steps(), n);
        for (r, realisation) in noise.iter().enumerate() {
            lanes_noise.set_run(r, realisation).unwrap();
        }
        for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
            for with_noise in [false, true] {
                let scalar: Vec<Outcome> = runs
                    .iter()
                    .zip(&noise)
                    .map(|(run, n)| simulate_with(algorithm, &plan, run, with_noise.then_some(n.as_slice())).unwrap())
                    .collect();
                for isa in Isa::available() {
                    let mut out = vec![Outcome::default(); runs.len()];
                    let noise = with_noise.then_some(&lanes_noise);
                    simulate_runs_on(isa, algorithm, &plan, &runs, noise, &mut out).unwrap();
                    for (r, (lane, one)) in out.iter().zip(&scalar).enumerate() {
                        assert_eq!(
                            bits(lane),
                            bits(one),
                            "n {n} {algorithm:?} {isa:?} noise {with_noise} run {r}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn the_observed_simulation_has_the_bits_of_the_kernel_and_shows_every_step() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
    for n in [1, 3, 6, 7] {
        let (plan, runs, noise) = setup(&mut rng, n);
        let mut seen = Vec::new();
        let observed = simulate_observed(&plan, &runs[1], Some(&noise[1]), |k, q, _, tau| {
            seen.push((k, q[0], tau[n - 1]))
        })
        .unwrap();
        let plain = simulate(&plan, &runs[1], Some(&noise[1])).unwrap();
        assert_eq!(bits(&observed), bits(&plain), "n {n}");
        assert_eq!(seen.len(), plan.steps());
        assert_eq!(seen[0].1, plan.start_q[0]);
        let last = plan.steps() - 1;
        assert_eq!(
            seen[last].2,
            plan.commanded_torque()[last * n + n - 1] + noise[1][last * n + n - 1]
        );
    }
}

#[test]
fn both_algorithms_simulate_the_same_motion() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
    for n in 1..=7 {
        let (plan, runs, noise) = setup(&mut rng, n);
        let aba = simulate_with(FdAlgorithm::Aba, &plan, &runs[0], Some(&noise[0])).unwrap();
        let crba = simulate_with(FdAlgorithm::CrbaCholesky, &plan, &runs[0], Some(&noise[0])).unwrap();
        assert!((aba.final_error_m - crba.final_error_m).abs() < 1e-12, "n {n}");
        for (a, c) in aba.final_q().iter().zip(crba.final_q()) {
            assert!((a - c).abs() < 1e-12, "n {n}");
        }
    }
}

#[test]
fn the_nominal_arm_without_noise_lands_within_a_shrinking_integration_error() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(33);
    let mut nominal = random_chain(&mut rng, 3);
    for link in nominal.links_mut() {
        link.friction = 0.5;
    }
    let task = joint_task(&mut rng, 3, 0.5);
    let error = |dt: f64| {
        let plan = Plan::new(&nominal, &task, dt).unwrap();
        simulate(&plan, &nominal, None).unwrap().final_error_m
    };
    // Explicit Euler is first order: 10× smaller dt, about 10× smaller error.
    let ratio = error(1e-3) / error(1e-4);
    assert!((5.0..20.0).contains(&ratio), "ratio {ratio}");
}

#[test]
fn inconsistent_calls_are_refused_not_run() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(35);
    let (plan, runs, noise) = setup(&mut rng, 3);
    let other = random_chain(&mut rng, 4);
    assert!(matches!(
        simulate(&plan, &other, None),
        Err(SimulationError::JointCount { got: 4, want: 3, .. })
    ));
    assert!(simulate(&plan, &runs[0], Some(&noise[0][1..])).is_err());
    let mut bad = runs[0];
    bad.links_mut()[1].m = -1.0;
    assert!(matches!(
        simulate(&plan, &bad, None),
        Err(SimulationError::Chain { .. })
    ));
    let mut out = vec![Outcome::default(); 2];
    assert!(simulate_runs(&plan, &runs, None, &mut out).is_err());
    let mut out = vec![Outcome::default(); runs.len()];
    let wrong = RunNoise::new(runs.len(), plan.steps() + 1, 3);
    assert!(simulate_runs(&plan, &runs, Some(&wrong), &mut out).is_err());
}

/// The schemes of docs/model.md §8 beside the study's: PD with each
/// integrator and substeps, a hold, torque limits, the path tracked.
fn schemes() -> Vec<Scheme> {
    let pd = |integrator, substeps, settle_s, track_path| Scheme {
        controller: Controller::Pd,
        integrator,
        substeps,
        settle_s,
        track_path,
    };
    vec![
        pd(Integrator::Euler, 1, 0.0, false),
        pd(Integrator::SemiImplicit, 2, 0.02, true),
        pd(Integrator::Rk4, 3, 0.01, true),
        Scheme {
            integrator: Integrator::Rk4,
            track_path: true,
            ..Scheme::default()
        },
    ]
}

/// Every lane has the one-lane path's bits under every scheme, with each
/// run's own gains and a torque limit that binds, on every instruction set.
#[test]
fn every_lane_has_the_bits_of_the_scalar_path_under_every_scheme() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(36);
    for n in [1, 2, 3, 6, 7] {
        let (motion_plan, mut runs, _) = setup(&mut rng, n);
        for run in runs.iter_mut() {
            for link in run.links_mut() {
                link.kp = rng.random_range(5.0..40.0);
                link.kd = rng.random_range(0.1..1.0);
                link.torque_limit = rng.random_range(0.5..20.0);
            }
        }
        let nominal = runs[0];
        let task = ChainTask {
            trajectory: motion_plan.trajectory,
            duration_s: motion_plan.duration_s,
            endpoints: Endpoints::Joint {
                start_q: motion_plan.start_q.clone(),
                destination_q: motion_plan.destination_q.clone(),
            },
        };
        for scheme in schemes() {
            let plan = Plan::with_scheme(&nominal, &task, 0.001, scheme).unwrap();
            assert_eq!(
                plan.steps(),
                plan.motion_steps() + (scheme.settle_s / 0.001).round() as usize
            );
            let noise: Vec<Vec<f64>> = (0..runs.len())
                .map(|_| (0..plan.steps() * n).map(|_| rng.random_range(-0.02..0.02)).collect())
                .collect();
            let mut lanes_noise = RunNoise::new(runs.len(), plan.steps(), n);
            for (r, realisation) in noise.iter().enumerate() {
                lanes_noise.set_run(r, realisation).unwrap();
            }
            let scalar: Vec<Outcome> = runs
                .iter()
                .zip(&noise)
                .map(|(run, noise)| simulate(&plan, run, Some(noise)).unwrap())
                .collect();
            for one in &scalar {
                assert_eq!(one.path_rms_m.is_some(), scheme.track_path, "{scheme:?}");
                assert!(one.final_error_m.is_finite(), "n {n} {scheme:?}");
            }
            for isa in Isa::available() {
                let mut out = vec![Outcome::default(); runs.len()];
                simulate_runs_on(isa, KERNEL_FD, &plan, &runs, Some(&lanes_noise), &mut out).unwrap();
                for (r, (lane, one)) in out.iter().zip(&scalar).enumerate() {
                    assert_eq!(bits(lane), bits(one), "n {n} {scheme:?} {isa:?} run {r}");
                }
            }
        }
    }
}

/// With dt fixed, the end state converges as the substeps grow: the error
/// against s = 64 falls by about 2 per doubling of s for the two Euler
/// steps (order 1) and about 16 for RK4 (order 4). The study's 2R as a
/// chain on its cubic task i (the commanded joint motion from its
/// closed-form inverse kinematics), dt = 4 ms, open loop.
#[test]
fn the_end_state_converges_at_the_integrators_orders_as_substeps_grow() {
    let rod = |l: f64, m: f64, b: f64| Link::new(l, 0.0, 0.0, 0.0, m).with_friction(b);
    let chain = Chain::new(&[rod(0.4, 2.0, 2.0), rod(0.4, 2.0, 3.5)])
        .unwrap()
        .with_gravity([0.0, -9.81, 0.0]);
    // The study's task i: (0.45, 0.15) → (0.15, 0.45), elbow +1, l = 0.4.
    let ik = |x: f64, y: f64| {
        let c2: f64 = (x * x + y * y - 0.32) / 0.32;
        let q2 = c2.acos();
        [y.atan2(x) - (0.4 * q2.sin()).atan2(0.4 + 0.4 * q2.cos()), q2]
    };
    let task = ChainTask {
        trajectory: TimeLaw::Cubic,
        duration_s: 1.0,
        endpoints: Endpoints::Joint {
            start_q: ik(0.45, 0.15).to_vec(),
            destination_q: ik(0.15, 0.45).to_vec(),
        },
    };
    for (integrator, low, high) in [
        (Integrator::Euler, 1.8, 2.2),
        (Integrator::SemiImplicit, 1.8, 2.2),
        (Integrator::Rk4, 13.0, 19.0),
    ] {
        let end = |substeps: u32| {
            let scheme = Scheme {
                integrator,
                substeps,
                ..Scheme::default()
            };
            let plan = Plan::with_scheme(&chain, &task, 0.004, scheme).unwrap();
            let out = simulate(&plan, &chain, None).unwrap();
            [out.final_q(), out.final_qd()].concat()
        };
        let reference = end(64);
        let error = |s: u32| {
            end(s)
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let errors: Vec<f64> = [1, 2, 4].into_iter().map(error).collect();
        println!("{integrator:?}: errors against s = 64 at s = 1, 2, 4: {errors:?}");
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!(
                (low..=high).contains(&ratio),
                "{integrator:?}: errors {errors:?} against s = 64, ratio {ratio}"
            );
        }
    }
}
