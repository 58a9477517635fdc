//! Agreement with the independently computed reference values of
//! `tests/data/serial_cases.json` (Pinocchio, checked against a numpy
//! implementation; docs/model.md §7 "Agreement to expect"): dynamics to 1e-12
//! relative (forward dynamics about 1e-16 · cond(M)), kinematics to
//! 1e-12 m, orthogonal arrays exactly, simulations and robust costs to
//! 1e-9 m, the planar 2R as a chain to the planar model to 1e-13 m (or
//! 1e-11 relative), through the inverse kinematics to about 1e-9 relative.
//! Each test prints the worst deviation it saw.

use std::f64::consts::PI;

use robopt_protocol::{Design, PlanarProblem as Problem, Task, Tolerance, Trajectory};
use robopt_worker::chain::{
    self, Body, Chain, ChainTask, Endpoints, FdAlgorithm, IkError, Link, NoiseFactor, OrthogonalArray, Outcome,
    Parameter, Plan, RunNoise,
};
use robopt_worker::planar::lanes::Isa;
use serde_json::Value;

fn cases() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/serial_cases.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).expect("serial cases are JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("an array: {v}"))
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn point(v: &Value) -> [f64; 3] {
    let n = numbers(v);
    [n[0], n[1], n[2]]
}

fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number: {v}"))
}

/// The worst deviation of a section, for the report.
#[derive(Default)]
struct Worst {
    value: f64,
    what: String,
}

impl Worst {
    fn see(&mut self, what: impl FnOnce() -> String, deviation: f64) {
        if deviation > self.value || deviation.is_nan() {
            self.value = deviation;
            self.what = what();
        }
    }

    fn print(&self, section: &str) {
        eprintln!("{section}: worst deviation {:.3e} ({})", self.value, self.what);
    }
}

/// `|got − want| ≤ tolerance`, remembered in `worst` as `|got − want| / scale`.
fn check(worst: &mut Worst, what: &str, got: f64, want: f64, scale: f64, tolerance: f64) {
    let deviation = (got - want).abs() / scale;
    worst.see(|| what.to_string(), deviation);
    assert!(
        deviation <= tolerance,
        "{what}: got {got:e}, reference {want:e}, deviation {deviation:e} > {tolerance:e}"
    );
}

/// One `[[arm.link]]` value: a number, `{ value, tolerance }` or
/// `{ bounds, tolerance }` (a design variable: its value from the design).
enum Spec {
    Fixed(f64, f64),
    Variable(f64),
}

fn spec(v: Option<&Value>, default: f64) -> Spec {
    match v {
        None => Spec::Fixed(default, 0.0),
        Some(Value::Number(x)) => Spec::Fixed(x.as_f64().unwrap(), 0.0),
        Some(table) => {
            let tolerance = table.get("tolerance").map_or(0.0, number);
            match table.get("value") {
                Some(value) => Spec::Fixed(number(value), tolerance),
                None => Spec::Variable(tolerance),
            }
        }
    }
}

/// The nominal chain of an `[arm]` table at a design (values of its design
/// variables in `design_names` order), and its noise factors (key-major).
fn arm(v: &Value, design_names: &[String], design: &[f64]) -> (Chain, Vec<NoiseFactor>) {
    let links_json = v["link"].as_array().unwrap();
    let mut links = Vec::new();
    let mut factors = Vec::new();
    for (i, l) in links_json.iter().enumerate() {
        let mut values = [0.0; 5];
        for (k, key) in chain::ParameterKey::ALL.into_iter().enumerate() {
            let parameter = Parameter::new(key, i + 1);
            let (value, tolerance) = match spec(l.get(key.name()), 0.0) {
                Spec::Fixed(x, t) => (x, t),
                Spec::Variable(t) => {
                    let at = design_names
                        .iter()
                        .position(|n| *n == parameter.to_string())
                        .unwrap_or_else(|| panic!("{parameter} is a design variable without a value"));
                    (design[at], t)
                }
            };
            values[k] = value;
            if tolerance != 0.0 {
                factors.push(NoiseFactor { parameter, tolerance });
            }
        }
        let [a, d, alpha, theta, m] = values;
        let mut link = Link::new(a, d, alpha, theta, m).with_friction(l.get("friction").map_or(0.0, number));
        if let Some(limits) = l.get("joint_limits") {
            let n = numbers(limits);
            link = link.with_joint_limits([n[0], n[1]]);
        }
        if let Some(radius) = l.get("radius") {
            link = link.with_radius(number(radius));
        }
        if let Some(com) = l.get("com") {
            let inertia = numbers(&l["inertia"]);
            let inertia_mass = l.get("inertia_mass").map_or(m, number);
            link = link.with_body(Body::Explicit {
                com: point(com),
                inertia: std::array::from_fn(|k| inertia[k]),
                inertia_mass,
            });
        }
        links.push(link);
    }
    factors.sort_by_key(|f| f.parameter);
    let mut chain = Chain::new(&links).unwrap();
    if let Some(g) = v.get("gravity") {
        chain = chain.with_gravity(point(g));
    }
    if let Some(t) = v.get("tool") {
        chain = chain.with_tool(point(t));
    }
    (chain, factors)
}

fn fixed_arm(v: &Value) -> Chain {
    arm(v, &[], &[]).0
}

fn trajectory(v: &Value) -> Trajectory {
    match v.as_str() {
        Some("cubic") => Trajectory::Cubic,
        Some("quintic") => Trajectory::Quintic,
        other => panic!("unknown trajectory {other:?}"),
    }
}

fn task(v: &Value) -> ChainTask {
    let endpoints = if v.get("start_q").is_some() {
        Endpoints::Joint {
            start_q: numbers(&v["start_q"]),
            destination_q: numbers(&v["destination_q"]),
        }
    } else {
        Endpoints::Cartesian {
            start: point(&v["start"]),
            destination: point(&v["destination"]),
            ik_seed: v.get("ik_seed").map(numbers).unwrap_or_default(),
        }
    };
    ChainTask {
        trajectory: robopt_worker::planar::trajectory::time_law_of(trajectory(&v["trajectory"])),
        duration_s: number(&v["duration"]),
        endpoints,
    }
}

fn dt(v: Option<&Value>) -> f64 {
    v.and_then(|s| s.get("dt")).map_or(0.001, number)
}

fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

/// Each run on the scalar path and in the kernel on every instruction set:
/// the kernel's lanes must have the scalar path's bits.
fn run_all(plan: &Plan, runs: &[Chain], noise: Option<&[Vec<f64>]>) -> Vec<Outcome> {
    let scalar: Vec<Outcome> = runs
        .iter()
        .enumerate()
        .map(|(r, run)| chain::simulate(plan, run, noise.map(|n| n[r].as_slice())).unwrap())
        .collect();
    let lane_noise = noise.map(|n| {
        let mut lanes = RunNoise::new(runs.len(), plan.steps(), plan.joints());
        for (r, realisation) in n.iter().enumerate() {
            lanes.set_run(r, realisation).unwrap();
        }
        lanes
    });
    for isa in Isa::available() {
        let mut out = vec![Outcome::default(); runs.len()];
        chain::simulate_runs_on(isa, chain::KERNEL_FD, plan, runs, lane_noise.as_ref(), &mut out).unwrap();
        for (r, (lane, one)) in out.iter().zip(&scalar).enumerate() {
            assert_eq!(
                lane.final_error_m.to_bits(),
                one.final_error_m.to_bits(),
                "{isa:?} run {r}: lanes and scalar path differ"
            );
            assert_eq!(lane, one, "{isa:?} run {r}");
        }
    }
    scalar
}

#[test]
fn dynamics_agree_with_the_reference() {
    let cases = cases();
    let cases = cases["dynamics"].as_array().unwrap();
    assert!(cases.len() >= 50);
    let (mut tau_worst, mut m_worst, mut fd_worst) = (Worst::default(), Worst::default(), Worst::default());
    for (i, case) in cases.iter().enumerate() {
        let chain = fixed_arm(&case["arm"]);
        let label = format!("case {i} ({})", case["label"].as_str().unwrap());
        let (q, qd) = (numbers(&case["q"]), numbers(&case["qd"]));
        let tau = chain::inverse_dynamics(&chain, &q, &qd, &numbers(&case["qdd"])).unwrap();
        let want = numbers(&case["tau"]);
        let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..q.len() {
            check(
                &mut tau_worst,
                &format!("{label} tau[{j}]"),
                tau[j],
                want[j],
                scale,
                1e-12,
            );
        }
        let m = chain::mass_matrix(&chain, &q).unwrap();
        let want_m: Vec<Vec<f64>> = case["mass_matrix"].as_array().unwrap().iter().map(numbers).collect();
        let scale = m.amax();
        for r in 0..q.len() {
            for c in 0..q.len() {
                check(
                    &mut m_worst,
                    &format!("{label} M[{r}][{c}]"),
                    m[(r, c)],
                    want_m[r][c],
                    scale,
                    1e-12,
                );
            }
        }
        let condition = number(&case["mass_matrix_condition"]);
        let want_qdd = numbers(&case["qdd_from_tau_applied"]);
        let scale = want_qdd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for algorithm in [FdAlgorithm::Aba, FdAlgorithm::CrbaCholesky] {
            let qdd = chain::forward_dynamics(&chain, algorithm, &q, &qd, &numbers(&case["tau_applied"])).unwrap();
            for j in 0..q.len() {
                // Relative to 1e-16 · cond(M), with a floor of 1e-12.
                let deviation = (qdd[j] - want_qdd[j]).abs() / scale;
                fd_worst.see(
                    || format!("{label} {algorithm:?} qdd[{j}], cond {condition:.1e}"),
                    deviation,
                );
                let allowed = (1e-16 * condition * 10.0).max(1e-12);
                assert!(
                    deviation <= allowed,
                    "{label} {algorithm:?} qdd[{j}]: {} vs {} ({deviation:e} > {allowed:e})",
                    qdd[j],
                    want_qdd[j]
                );
            }
        }
    }
    tau_worst.print("dynamics tau (relative)");
    m_worst.print("dynamics mass matrix (relative)");
    fd_worst.print("dynamics forward (relative)");
}

#[test]
fn kinematics_agree_with_the_reference() {
    let cases = cases();
    let kinematics = &cases["kinematics"];
    let mut worst = Worst::default();
    for (i, case) in kinematics["fk"].as_array().unwrap().iter().enumerate() {
        let chain = fixed_arm(&case["arm"]);
        let q = numbers(&case["q"]);
        let p = chain::forward_kinematics(&chain, &q).unwrap();
        let want = point(&case["position"]);
        let j = chain::jacobian(&chain, &q).unwrap();
        let want_j: Vec<Vec<f64>> = case["jacobian"].as_array().unwrap().iter().map(numbers).collect();
        for r in 0..3 {
            check(&mut worst, &format!("fk case {i} p[{r}]"), p[r], want[r], 1.0, 1e-12);
            for c in 0..q.len() {
                check(
                    &mut worst,
                    &format!("fk case {i} J[{r}][{c}]"),
                    j[(r, c)],
                    want_j[r][c],
                    1.0,
                    1e-12,
                );
            }
        }
    }
    worst.print("kinematics fk (m)");

    let mut worst = Worst::default();
    let ik = kinematics["ik"].as_array().unwrap();
    assert!(ik.iter().any(|c| c["converged"] == false));
    for (i, case) in ik.iter().enumerate() {
        let chain = fixed_arm(&case["arm"]);
        let target = point(&case["target"]);
        let outcome = chain::inverse_kinematics(&chain, target, &numbers(&case["ik_seed"]));
        if case["converged"].as_bool().unwrap() {
            let solution = outcome.unwrap_or_else(|e| panic!("ik case {i}: {e}"));
            assert_eq!(
                solution.iterations as i64,
                case["iterations"].as_i64().unwrap(),
                "ik case {i}"
            );
            for (j, want) in numbers(&case["q"]).iter().enumerate() {
                check(
                    &mut worst,
                    &format!("ik case {i} q[{j}]"),
                    solution.q[j],
                    *want,
                    1.0,
                    1e-12,
                );
            }
            let reached = chain::forward_kinematics(&chain, &solution.q).unwrap();
            assert!(chain::distance(reached, target) <= 1e-12, "ik case {i}");
        } else {
            assert!(
                matches!(outcome, Err(IkError::Unreachable { .. })),
                "ik case {i}: {outcome:?}"
            );
        }
    }
    worst.print("kinematics ik (rad)");

    for (i, case) in kinematics["joint_limits"].as_array().unwrap().iter().enumerate() {
        let chain = fixed_arm(&case["arm"]);
        let ChainTask {
            endpoints: Endpoints::Joint { start_q, destination_q },
            ..
        } = task(&case["task"])
        else {
            panic!("joint-limit case {i} is a joint-space task")
        };
        let violated = chain.joint_limit_violation(&start_q).unwrap().is_some()
            || chain.joint_limit_violation(&destination_q).unwrap().is_some();
        assert_eq!(!violated, case["feasible"].as_bool().unwrap(), "joint-limit case {i}");
        if violated {
            assert_eq!(case["reason"], "joint limits");
        }
    }
}

#[test]
fn orthogonal_arrays_are_the_references_exactly() {
    let cases = cases();
    let arrays = &cases["arrays"];
    for size in arrays["sizes"].as_array().unwrap() {
        let k = size["k"].as_u64().unwrap() as usize;
        let array = OrthogonalArray::for_factors(k).unwrap();
        assert_eq!(array.runs() as u64, size["runs"].as_u64().unwrap(), "k {k}");
        assert_eq!(array.name(), size["array"].as_str().unwrap(), "k {k}");
        let columns: Vec<usize> = numbers(&size["columns"]).iter().map(|c| *c as usize).collect();
        assert_eq!(array.factor_columns(), columns, "k {k}");
    }
    for rows in arrays["rows"].as_array().unwrap() {
        let k = rows["k"].as_u64().unwrap() as usize;
        let want: Vec<Vec<u8>> = rows["levels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| numbers(r).iter().map(|x| *x as u8).collect())
            .collect();
        assert_eq!(OrthogonalArray::for_factors(k).unwrap().levels(), want, "k {k}");
    }
}

/// `n_k[j] = A[j] sin(ω[j] k dt + φ[j])`, k = 0 … N−1, at entry `k·n + j`.
fn formula_noise(formula: &Value, steps: usize, dt: f64) -> Vec<f64> {
    let (a, omega, phi) = (
        numbers(&formula["A"]),
        numbers(&formula["omega"]),
        numbers(&formula["phi"]),
    );
    let n = a.len();
    (0..steps * n)
        .map(|kj| {
            let (k, j) = (kj / n, kj % n);
            a[j] * (omega[j] * k as f64 * dt + phi[j]).sin()
        })
        .collect()
}

fn check_vector(worst: &mut Worst, what: &str, got: &[f64], want: &Value, tolerance: f64) {
    let want = numbers(want);
    assert_eq!(got.len(), want.len(), "{what}");
    for (j, (g, w)) in got.iter().zip(&want).enumerate() {
        check(worst, &format!("{what}[{j}]"), *g, *w, 1.0, tolerance);
    }
}

/// The pre-work checks along q(t_k), k = 0 … N, against the reference's
/// informational figures (to 1e-9 relative).
fn check_checks(worst: &mut Worst, what: &str, nominal: &Chain, plan: &Plan, want: &Value) {
    let configurations: Vec<Vec<f64>> = plan.configurations().collect();
    let mass = chain::mass_matrix_check(nominal, &configurations).unwrap().unwrap();
    assert!(mass.is_positive_definite(), "{what}: {mass:?}");
    let euler = chain::euler_check(nominal, plan.dt, &configurations).unwrap().unwrap();
    for (name, got, key) in [
        ("min eigenvalue", mass.min_eigenvalue, "mass_matrix_min_eigenvalue"),
        ("max condition", mass.max_condition, "mass_matrix_max_condition"),
        ("Euler figure", euler.figure, "euler_figure_max"),
    ] {
        let reference = number(&want[key]);
        check(worst, &format!("{what} {name}"), got, reference, reference.abs(), 1e-9);
    }
}

#[test]
fn simulations_agree_with_the_reference_to_1e9_m() {
    let cases = cases();
    let cases = cases["simulate"].as_array().unwrap();
    assert!(cases.len() >= 10);
    let (mut worst, mut plan_worst, mut check_worst) = (Worst::default(), Worst::default(), Worst::default());
    let mut with_noise = 0;
    for (i, case) in cases.iter().enumerate() {
        let what = format!("simulate case {i} ({})", case["label"].as_str().unwrap());
        let nominal = fixed_arm(&case["arm"]);
        let mut actual = nominal;
        for (name, value) in case["actual"].as_object().unwrap() {
            actual.set(Parameter::parse(name).unwrap(), number(value)).unwrap();
        }
        let plan = Plan::new(&nominal, &task(&case["task"]), dt(case.get("simulation"))).unwrap();
        check_vector(&mut plan_worst, &format!("{what} qs"), &plan.start_q, &case["qs"], 1e-9);
        check_vector(
            &mut plan_worst,
            &format!("{what} qf"),
            &plan.destination_q,
            &case["qf"],
            1e-9,
        );
        check_vector(
            &mut plan_worst,
            &format!("{what} desired"),
            &plan.desired_point,
            &case["desired_point"],
            1e-9,
        );
        if let Some(iterations) = case.get("ik_iterations") {
            let want: Vec<usize> = numbers(iterations).iter().map(|x| *x as usize).collect();
            assert_eq!(plan.ik_iterations.map(|i| i.to_vec()), Some(want), "{what}");
        }
        let noise = case.get("torque_noise_formula").map(|f| {
            with_noise += 1;
            vec![formula_noise(f, plan.steps(), plan.dt)]
        });
        let outcome = run_all(&plan, &[actual], noise.as_deref())[0];
        check_vector(
            &mut worst,
            &format!("{what} final_q"),
            outcome.final_q(),
            &case["final_q"],
            1e-9,
        );
        check_vector(
            &mut worst,
            &format!("{what} final_qd"),
            outcome.final_qd(),
            &case["final_qd"],
            1e-9,
        );
        check_vector(
            &mut worst,
            &format!("{what} final_position"),
            &outcome.final_position,
            &case["final_position"],
            1e-9,
        );
        check(
            &mut worst,
            &format!("{what} final_error_m"),
            outcome.final_error_m,
            number(&case["final_error_m"]),
            1.0,
            1e-9,
        );
        check_checks(&mut check_worst, &what, &nominal, &plan, &case["checks"]);
    }
    assert!(with_noise > 0, "the reference holds cases with a torque disturbance");
    worst.print("simulate final state (m, rad, rad/s)");
    plan_worst.print("simulate plan qs/qf/desired");
    check_worst.print("simulate checks (relative)");
}

/// A robust cost without disturbance: the array, each run's parameters and
/// error, the mean.
fn check_robust_cost(
    worsts: &mut [Worst; 3],
    what: &str,
    nominal: &Chain,
    factors: &[NoiseFactor],
    plan: &Plan,
    case: &Value,
) {
    let (array, runs) = chain::run_chains(nominal, factors).unwrap();
    let want_runs = case["run_parameters"].as_array().unwrap();
    assert_eq!(runs.len(), want_runs.len(), "{what}");
    for (r, (run, want)) in runs.iter().zip(want_runs).enumerate() {
        let got: Vec<f64> = factors.iter().map(|f| run.get(f.parameter).unwrap()).collect();
        for (f, (g, w)) in got.iter().zip(numbers(want)).enumerate() {
            assert_eq!(*g, w, "{what} run {r} factor {f}");
        }
    }
    let _ = array;
    let outcomes = run_all(plan, &runs, None);
    let errors: Vec<f64> = outcomes.iter().map(|o| o.final_error_m).collect();
    for (r, (got, want)) in errors.iter().zip(numbers(&case["run_errors_m"])).enumerate() {
        check(&mut worsts[0], &format!("{what} run {r} error"), *got, want, 1.0, 1e-9);
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    check(
        &mut worsts[1],
        &format!("{what} mean"),
        mean,
        number(&case["mean_error_m"]),
        1.0,
        1e-9,
    );
    check_vector(&mut worsts[2], &format!("{what} qs"), &plan.start_q, &case["qs"], 1e-9);
    check_vector(
        &mut worsts[2],
        &format!("{what} qf"),
        &plan.destination_q,
        &case["qf"],
        1e-9,
    );
    check_vector(
        &mut worsts[2],
        &format!("{what} desired"),
        &plan.desired_point,
        &case["desired_point"],
        1e-9,
    );
}

fn check_array(what: &str, factors: &[NoiseFactor], case: &Value) {
    let array = OrthogonalArray::for_factors(factors.len()).unwrap();
    let factor_names: Vec<String> = factors.iter().map(|f| f.parameter.to_string()).collect();
    assert_eq!(factor_names, names(&case["noise_factors"]), "{what}");
    let tolerances: Vec<f64> = factors.iter().map(|f| f.tolerance).collect();
    assert_eq!(tolerances, numbers(&case["tolerances"]), "{what}");
    assert_eq!(factors.len() as u64, case["k"].as_u64().unwrap(), "{what}");
    assert_eq!(array.name(), case["array"].as_str().unwrap(), "{what}");
    let columns: Vec<f64> = array.factor_columns().iter().map(|c| *c as f64).collect();
    assert_eq!(columns, numbers(&case["columns"]), "{what}");
    if let Some(levels) = case.get("levels") {
        let want: Vec<Vec<u8>> = levels
            .as_array()
            .unwrap()
            .iter()
            .map(|r| numbers(r).iter().map(|x| *x as u8).collect())
            .collect();
        assert_eq!(array.levels(), want, "{what}");
    }
}

#[test]
fn robust_costs_without_disturbance_agree_with_the_reference_to_1e9_m() {
    let cases = cases();
    let cases = cases["robust_cost_without_torque_noise"].as_array().unwrap();
    assert!(cases.len() >= 10);
    let mut worsts: [Worst; 3] = Default::default();
    let mut check_worst = Worst::default();
    for (i, case) in cases.iter().enumerate() {
        let what = format!("robust case {i} ({})", case["label"].as_str().unwrap());
        let (nominal, factors) = arm(&case["arm"], &names(&case["design_names"]), &numbers(&case["design"]));
        check_array(&what, &factors, case);
        let plan = Plan::new(&nominal, &task(&case["task"]), dt(case.get("simulation"))).unwrap();
        check_robust_cost(&mut worsts, &what, &nominal, &factors, &plan, case);
        check_checks(&mut check_worst, &what, &nominal, &plan, &case["checks"]);
    }
    worsts[0].print("robust run errors (m)");
    worsts[1].print("robust mean (m)");
    worsts[2].print("robust plan qs/qf/desired");
    check_worst.print("robust checks (relative)");
}

#[test]
fn problems_designs_agree_with_the_reference_to_1e9_m() {
    let cases = cases();
    let cases = cases["problems"].as_array().unwrap();
    assert!(!cases.is_empty());
    let mut worsts: [Worst; 3] = Default::default();
    let mut check_worst = Worst::default();
    for (i, case) in cases.iter().enumerate() {
        let problem = &case["problem"];
        let design_names = names(&case["design_names"]);
        let disturbance = numbers(&problem["disturbance"]["torque_sigma"]);
        assert!(
            disturbance.iter().all(|s| *s == 0.0),
            "problem {i}: the reference has no disturbance"
        );
        for (d, design) in case["designs"].as_array().unwrap().iter().enumerate() {
            let what = format!("problem {i} ({}) design {d}", case["label"].as_str().unwrap());
            let (nominal, factors) = arm(&problem["arm"], &design_names, &numbers(&design["design"]));
            check_array(&what, &factors, case);
            assert!(
                design["feasible"].as_bool().unwrap(),
                "{what}: the reference's designs are feasible"
            );
            let plan = Plan::new(&nominal, &task(&problem["task"]), dt(problem.get("simulation"))).unwrap();
            check_robust_cost(&mut worsts, &what, &nominal, &factors, &plan, design);
            check_checks(&mut check_worst, &what, &nominal, &plan, &design["checks"]);
        }
    }
    worsts[0].print("problems run errors (m)");
    worsts[1].print("problems mean (m)");
    worsts[2].print("problems plan qs/qf/desired");
    check_worst.print("problems checks (relative)");
}

/// §2's closed-form corner errors of a planar design.
fn planar_errors(case: &Value, design: Design, tolerance: [f64; 4]) -> Vec<f64> {
    let t = &case["planar_2r_task"];
    let start = numbers(&t["start"]);
    let destination = numbers(&t["destination"]);
    let problem = Problem {
        task: Task {
            trajectory: trajectory(&t["trajectory"]),
            start: [start[0], start[1]],
            destination: [destination[0], destination[1]],
            duration: number(&t["duration"]),
            elbow_sign: t["elbow_sign"].as_i64().unwrap() as i32,
            ..Task::default()
        },
        tolerance: Tolerance {
            l1: tolerance[0],
            l2: tolerance[1],
            m1: tolerance[2],
            m2: tolerance[3],
        },
        ..Problem::default()
    };
    let plan = robopt_worker::CommandPlan::new(&problem, design).unwrap();
    let corners: Vec<Design> = if tolerance.iter().all(|t| *t == 0.0) {
        vec![design]
    } else {
        robopt_worker::planar::corners::corner_designs(design, tolerance).to_vec()
    };
    corners
        .iter()
        .map(|c| robopt_worker::simulate(&plan, &robopt_worker::Arm::new(*c, &problem.simulation), None).final_error_m)
        .collect()
}

#[test]
fn the_planar_2r_as_a_chain_agrees_with_the_planar_model() {
    let cases = cases();
    let cases = cases["equivalence_planar_2r"].as_array().unwrap();
    assert!(cases.len() >= 30);
    let (mut joint_worst, mut planar_worst) = (Worst::default(), Worst::default());
    let (mut dls_worst, mut branch_worst) = (Worst::default(), Worst::default());
    let design_names: Vec<String> = ["a1", "a2", "m1", "m2"].map(String::from).to_vec();
    for (i, case) in cases.iter().enumerate() {
        let what = format!("equivalence case {i} ({})", case["case"].as_str().unwrap());
        let design = numbers(&case["design"]);
        let tolerance = numbers(&case["tolerance"]);
        let mut dh_arm = case["dh_arm"].clone();
        // The tolerances of this case on the design variables.
        for (l, link) in dh_arm["link"].as_array_mut().unwrap().iter_mut().enumerate() {
            for (k, key) in ["a", "m"].into_iter().enumerate() {
                if tolerance[2 * k + l] != 0.0 {
                    link[key]["tolerance"] = tolerance[2 * k + l].into();
                }
            }
        }
        let (nominal, factors) = arm(&dh_arm, &design_names, &design);
        let plan = Plan::new(&nominal, &task(&case["dh_task"]), 0.001).unwrap();
        let (_, runs) = chain::run_chains(&nominal, &factors).unwrap();
        let errors: Vec<f64> = run_all(&plan, &runs, None).iter().map(|o| o.final_error_m).collect();
        let want = numbers(&case["run_errors_dh_m"]);
        let planar = planar_errors(
            case,
            Design::new(design[0], design[1], design[2], design[3]),
            std::array::from_fn(|k| tolerance[k]),
        );
        assert_eq!(errors.len(), want.len(), "{what}");
        for (r, e) in errors.iter().enumerate() {
            // 1e-13 m absolute or 1e-11 relative.
            for (reference, worst, against) in [
                (want[r], &mut joint_worst, "reference"),
                (planar[r], &mut planar_worst, "planar model"),
            ] {
                let deviation = (e - reference).abs();
                worst.see(|| format!("{what} run {r} vs the {against}"), deviation);
                assert!(
                    deviation <= 1e-13 || deviation <= 1e-11 * reference.abs(),
                    "{what} run {r}: {e:e} vs the {against} {reference:e}"
                );
            }
        }

        let dls = &case["cartesian_dls"];
        assert!(dls["feasible"].as_bool().unwrap(), "{what}");
        let plan = Plan::new(&nominal, &task(&dls["task"]), 0.001).unwrap();
        // Stored only where robust (the last residual clear of 1e-12 m).
        if let Some(iterations) = dls.get("ik_iterations") {
            let want: Vec<usize> = numbers(iterations).iter().map(|x| *x as usize).collect();
            assert_eq!(plan.ik_iterations.map(|i| i.to_vec()), Some(want), "{what}");
        }
        check_vector(
            &mut Worst::default(),
            &format!("{what} DLS qs"),
            &plan.start_q,
            &dls["qs"],
            1e-9,
        );
        check_vector(
            &mut Worst::default(),
            &format!("{what} DLS qf"),
            &plan.destination_q,
            &dls["qf"],
            1e-9,
        );
        let errors: Vec<f64> = run_all(&plan, &runs, None).iter().map(|o| o.final_error_m).collect();
        for (r, (e, reference)) in errors.iter().zip(numbers(&dls["run_errors_m"])).enumerate() {
            check(
                &mut dls_worst,
                &format!("{what} DLS run {r}"),
                *e,
                reference,
                reference,
                1e-9,
            );
        }
        // Section 2's elbow +1 solution, as the reference says.
        assert!(dls["matches_section_2_elbow_plus_1"].as_bool().unwrap());
        let t = &case["planar_2r_task"];
        for (label, got) in [("start", &plan.start_q), ("destination", &plan.destination_q)] {
            let p = numbers(&t[label]);
            let closed_form =
                robopt_worker::planar::kinematics::inverse_kinematics(design[0], design[1], [p[0], p[1]], 1).unwrap();
            for j in 0..2 {
                check(
                    &mut branch_worst,
                    &format!("{what} DLS {label} vs §2 IK"),
                    got[j],
                    closed_form[j],
                    1.0,
                    1e-9,
                );
            }
        }
    }
    joint_worst.print("equivalence joint-space vs reference (m)");
    planar_worst.print("equivalence joint-space vs planar model (m)");
    dls_worst.print("equivalence Cartesian DLS run errors (relative)");
    branch_worst.print("equivalence DLS q vs §2 closed-form IK (rad)");
}

#[test]
fn the_other_branch_cases_leave_the_joint_limits_as_the_reference_says() {
    let cases = cases();
    let cases = cases["equivalence_planar_2r_other_branch"].as_array().unwrap();
    assert!(!cases.is_empty());
    let design_names: Vec<String> = ["a1", "a2", "m1", "m2"].map(String::from).to_vec();
    for (i, case) in cases.iter().enumerate() {
        let (nominal, _) = arm(&case["dh_arm"], &design_names, &numbers(&case["design"]));
        let plan = Plan::new(&nominal, &task(&case["cartesian_task"]), 0.001).unwrap();
        let mut worst = Worst::default();
        check_vector(
            &mut worst,
            &format!("other branch {i} qs"),
            &plan.start_q,
            &case["qs"],
            1e-9,
        );
        check_vector(
            &mut worst,
            &format!("other branch {i} qf"),
            &plan.destination_q,
            &case["qf"],
            1e-9,
        );
        let violated = [&plan.start_q, &plan.destination_q]
            .iter()
            .any(|q| nominal.joint_limit_violation(q).unwrap().is_some());
        assert_eq!(!violated, case["feasible"].as_bool().unwrap(), "other branch {i}");
        assert!(nominal.links().iter().all(|l| l.joint_limits == [-PI, PI]));
        worst.print(&format!("other branch {i} qs/qf"));
    }
}
