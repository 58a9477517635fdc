//! The problem-file keys of docs/model.md §8 for both kinds of arm: `[control]`
//! (kind, kp, kd, torque_limit), `[simulation] integrator` and `substeps`,
//! `[task] settle` and `error`. Every refusal names its key path and the
//! value as written; a problem with every key set reads back from its TOML
//! and its JSON; a file without them reads as before; the gains follow the
//! arm's parameters in the design vector and the noise factors.

use robopt_protocol::dh::{Key, Param};
use robopt_protocol::{Control, ControlKind, ErrorMeasure, Integrator, PlanarProblem, Problem, ProblemError};

/// The two kinds of arm a case is written for.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Planar,
    Dh,
}

impl Kind {
    fn joints(self) -> usize {
        match self {
            Kind::Planar => 2,
            Kind::Dh => 3,
        }
    }
}

/// A 3R arm with a designed, toleranced `a2` and a toleranced `m3`.
const DH_ARM: &str = r#"[arm]
kind = "dh"

[[arm.link]]
d = 0.3
alpha = 1.5707963267948966
m = 3.0
radius = 0.03
friction = 1.0

[[arm.link]]
a = { bounds = [0.25, 0.35], tolerance = 1e-4 }
m = 2.5
radius = 0.02
friction = 0.5

[[arm.link]]
a = 0.3
m = { value = 1.2, tolerance = 1e-3 }
radius = 0.02
friction = 0.25
"#;

const DH_TASK: &str = "duration = 0.5\nstart_q = [0.0, 0.5, -0.5]\ndestination_q = [0.5, 0.8, -1.0]\n";

/// A problem file of `kind` with `sections` (name, body) added; a `task`
/// body joins the DH arm's task lines.
fn file(kind: Kind, sections: &[(&str, &str)]) -> String {
    let mut text = match kind {
        Kind::Planar => String::new(),
        Kind::Dh => DH_ARM.to_string(),
    };
    let task = sections.iter().find(|(name, _)| *name == "task").map(|(_, body)| *body);
    if let Kind::Dh = kind {
        text.push_str(&format!("\n[task]\n{DH_TASK}{}\n", task.unwrap_or("")));
    } else if let Some(body) = task {
        text.push_str(&format!("\n[task]\n{body}\n"));
    }
    for (name, body) in sections.iter().filter(|(name, _)| *name != "task") {
        text.push_str(&format!("\n[{name}]\n{body}\n"));
    }
    text
}

/// A list of `n` gains: `first`, then 1.0 for every other joint.
fn gains(first: &str, n: usize) -> String {
    let mut entries = vec![first.to_string()];
    entries.resize(n, "1.0".to_string());
    format!("[{}]", entries.join(", "))
}

/// A list of `n` gains: 1.0, then `second`, then 1.0.
fn second(second: &str, n: usize) -> String {
    let mut entries = vec!["1.0".to_string(); n];
    entries[1] = second.to_string();
    format!("[{}]", entries.join(", "))
}

/// The refusal of `text`: its key path, its value and its reason.
fn refusal(text: &str) -> (String, String, String) {
    match Problem::from_toml(text) {
        Err(ProblemError::Invalid { field, value, reason }) => (field, value, reason),
        Err(other) => panic!("{text}\nwas refused without naming a key: {other}"),
        Ok(problem) => panic!("{text}\nwas accepted: {problem:?}"),
    }
}

/// `sections` of `kind` are refused at `field` with `value` (exactly) and a
/// reason containing `says`.
fn assert_refused(kind: Kind, sections: &[(&str, &str)], field: &str, value: &str, says: &str) {
    let text = file(kind, sections);
    let (f, v, reason) = refusal(&text);
    assert_eq!(
        (f.as_str(), v.as_str()),
        (field, value),
        "{kind:?} {sections:?}: {reason}"
    );
    assert!(
        reason.contains(says),
        "{kind:?} {sections:?}: {f} = {v}: {reason:?} lacks {says:?}"
    );
}

#[test]
fn the_base_files_are_valid() {
    for kind in [Kind::Planar, Kind::Dh] {
        let problem = Problem::from_toml(&file(kind, &[])).unwrap();
        assert_eq!(problem.joints(), kind.joints());
    }
}

#[test]
fn a_bad_name_is_refused_naming_the_key_the_value_and_the_names() {
    for kind in [Kind::Planar, Kind::Dh] {
        let cases: [(&str, &str, &str, &str, &str); 6] = [
            (
                "control",
                "kind = \"pid\"",
                "control.kind",
                "\"pid\"",
                "\"open-loop\", \"pd\"",
            ),
            ("control", "kind = 1", "control.kind", "1", "must be a string"),
            (
                "simulation",
                "integrator = \"rk5\"",
                "simulation.integrator",
                "\"rk5\"",
                "\"euler\", \"semi-implicit\", \"rk4\"",
            ),
            (
                "simulation",
                "integrator = \"RK4\"",
                "simulation.integrator",
                "\"RK4\"",
                "the integrators are",
            ),
            (
                "task",
                "error = \"median\"",
                "task.error",
                "\"median\"",
                "\"final\", \"path-rms\", \"path-max\", \"spread\"",
            ),
            ("task", "error = true", "task.error", "true", "must be a string"),
        ];
        for (section, body, field, value, says) in cases {
            assert_refused(kind, &[(section, body)], field, value, says);
        }
    }
}

#[test]
fn substeps_are_a_whole_number_from_1_to_1000() {
    for kind in [Kind::Planar, Kind::Dh] {
        for (body, value, says) in [
            ("substeps = 0", "0", "1000"),
            ("substeps = -2", "-2", "1000"),
            ("substeps = 1001", "1001", "1000"),
            ("substeps = 99999999999", "99999999999", "1000"),
            ("substeps = 1.5", "1.5", "whole number"),
            ("substeps = 2.0", "2.0", "whole number"),
            ("substeps = \"4\"", "\"4\"", "whole number"),
        ] {
            assert_refused(kind, &[("simulation", body)], "simulation.substeps", value, says);
        }
        for n in [1, 2, 1000] {
            let problem = Problem::from_toml(&file(kind, &[("simulation", &format!("substeps = {n}"))])).unwrap();
            assert_eq!(problem.substeps(), n);
        }
    }
}

#[test]
fn settle_is_a_finite_time_of_zero_or_more() {
    for kind in [Kind::Planar, Kind::Dh] {
        for (body, value) in [("settle = -0.5", "-0.5"), ("settle = -1", "-1")] {
            assert_refused(kind, &[("task", body)], "task.settle", value, ">= 0");
        }
        let (field, value, _) = refusal(&file(kind, &[("task", "settle = nan")]));
        assert_eq!((field.as_str(), value.as_str()), ("task.settle", "NaN"));
        let (field, value, _) = refusal(&file(kind, &[("task", "settle = inf")]));
        assert_eq!((field.as_str(), value.as_str()), ("task.settle", "inf"));
        let (field, value, _) = refusal(&file(kind, &[("task", "settle = \"1s\"")]));
        assert_eq!((field.as_str(), value.as_str()), ("task.settle", "\"1s\""));
    }
}

#[test]
fn the_work_of_one_simulation_is_capped_naming_the_keys() {
    for kind in [Kind::Planar, Kind::Dh] {
        // 0.5 s (DH) or 1 s (planar) of motion at 1 ms and 2000 s of hold.
        let (field, value, reason) = refusal(&file(kind, &[("task", "settle = 2000.0")]));
        assert_eq!((field.as_str(), value.as_str()), ("task.settle", "2000"), "{reason}");
        assert!(
            reason.contains("1000000") && reason.contains("simulation.dt") && reason.contains("task.duration"),
            "{reason}"
        );
        // 10 s of hold × 1000 substeps: 1e7 and more integration steps.
        let (field, value, reason) = refusal(&file(
            kind,
            &[("task", "settle = 10.0"), ("simulation", "substeps = 1000")],
        ));
        assert_eq!(
            (field.as_str(), value.as_str()),
            ("simulation.substeps", "1000"),
            "{reason}"
        );
        assert!(
            reason.contains("10000000") && reason.contains("task.settle") && reason.contains("at most"),
            "{reason}"
        );
        // At the cap exactly: 1000 periods of motion (planar) or 500 plus
        // 500 of hold (DH) × 1000 substeps = 1e6, well within.
        let settle = match kind {
            Kind::Planar => "settle = 0.0",
            Kind::Dh => "settle = 0.5",
        };
        let problem = Problem::from_toml(&file(kind, &[("task", settle), ("simulation", "substeps = 1000")])).unwrap();
        assert_eq!(problem.total_steps(), 1000);
    }
}

#[test]
fn the_controller_kind_and_its_gains_must_agree() {
    for kind in [Kind::Planar, Kind::Dh] {
        let n = kind.joints();
        let kp = format!("kp = {}", gains("1.0", n));
        let kd = format!("kd = {}", gains("1.0", n));
        // Gains with open loop (said or by default) would be unused.
        for body in [kp.clone(), format!("kind = \"open-loop\"\n{kd}")] {
            let (field, value, reason) = refusal(&file(kind, &[("control", &body)]));
            assert!(field == "control.kp" || field == "control.kd", "{field}");
            assert_eq!(value, gains("1.0", n));
            assert!(reason.contains("unused") && reason.contains("\"pd\""), "{reason}");
        }
        // pd needs both.
        let body = format!("kind = \"pd\"\n{kp}");
        assert_refused(
            kind,
            &[("control", &body)],
            "control.kd",
            "missing",
            &format!("{n} values"),
        );
        let body = format!("kind = \"pd\"\n{kd}");
        assert_refused(kind, &[("control", &body)], "control.kp", "missing", "N·m/rad");
        // A list of the wrong length names the joint count.
        let short = gains("1.0", n - 1);
        let body = format!("kind = \"pd\"\nkp = {short}\n{kd}");
        assert_refused(
            kind,
            &[("control", &body)],
            "control.kp",
            &short,
            &format!(
                "needs {n} gains, one per joint (the arm has {n} joints), but has {}",
                n - 1
            ),
        );
        let long = gains("1.0", n + 1);
        let body = format!("kind = \"pd\"\n{kp}\nkd = {long}");
        assert_refused(
            kind,
            &[("control", &body)],
            "control.kd",
            &long,
            &format!("has {}", n + 1),
        );
        let body = format!("kind = \"pd\"\nkp = 100.0\n{kd}");
        assert_refused(
            kind,
            &[("control", &body)],
            "control.kp",
            "100.0",
            &format!("{n} gains"),
        );
    }
}

#[test]
fn a_bad_gain_is_refused_at_its_entry() {
    for kind in [Kind::Planar, Kind::Dh] {
        let n = kind.joints();
        let kd = format!("kd = {}", gains("1.0", n));
        // (second kp entry, field, value, reason)
        let cases = [
            (
                "-1.0",
                "control.kp[1]",
                "-1.0",
                "a gain is a finite number >= 0 (kp2, N·m/rad)",
            ),
            ("-3", "control.kp[1]", "-3", ">= 0"),
            ("nan", "control.kp[1]", "NaN", "finite"),
            ("inf", "control.kp[1]", "inf", "finite"),
            (
                "\"stiff\"",
                "control.kp[1]",
                "\"stiff\"",
                "a parameter is a number (N·m/rad)",
            ),
            (
                "{ bounds = [5.0, 1.0] }",
                "control.kp[1].bounds",
                "[5.0, 1.0]",
                "min must not exceed max",
            ),
            (
                "{ bounds = [-1.0, 1.0], tolerance = 0.1 }",
                "control.kp[1].bounds",
                "[-1.0, 1.0]",
                "a gain's bounds are >= 0 (kp2",
            ),
            ("{ bounds = [1.0] }", "control.kp[1].bounds", "[1.0]", "two numbers"),
            (
                "{ value = 1.0, tolerance = -0.5 }",
                "control.kp[1].tolerance",
                "-0.5",
                "a tolerance is a ±3σ half-width >= 0 (N·m/rad)",
            ),
            (
                "{ value = 1.0, tolerance = 2.0 }",
                "control.kp[1]",
                "{ tolerance = 2.0, value = 1.0 }",
                "kp2 less its tolerance is -1",
            ),
            (
                "{ bounds = [0.5, 3.0], tolerance = 1.0 }",
                "control.kp[1]",
                "{ bounds = [0.5, 3.0], tolerance = 1.0 }",
                "at most 0.5",
            ),
            (
                "{ value = 1.0, bounds = [0.0, 2.0] }",
                "control.kp[1]",
                "{ bounds = [0.0, 2.0], value = 1.0 }",
                "not both",
            ),
            (
                "{ tolerance = 1.0 }",
                "control.kp[1]",
                "{ tolerance = 1.0 }",
                "needs value",
            ),
            (
                "{ value = 1.0, tol = 0.1 }",
                "control.kp[1].tol",
                "0.1",
                "unknown key of [control.kp[1]]",
            ),
        ];
        for (entry, field, value, says) in cases {
            let body = format!("kind = \"pd\"\nkp = {}\n{kd}", second(entry, n));
            assert_refused(kind, &[("control", &body)], field, value, says);
        }
        // The same rules for kd, in its unit.
        let body = format!("kind = \"pd\"\nkp = {}\nkd = {}", gains("1.0", n), gains("-0.1", n));
        assert_refused(kind, &[("control", &body)], "control.kd[0]", "-0.1", "kd1, N·m·s/rad");
        // A gain of 0 and a tolerance down to 0 are allowed.
        let body = format!(
            "kind = \"pd\"\nkp = {}\nkd = {}",
            second("{ value = 1.0, tolerance = 1.0 }", n),
            gains("0.0", n)
        );
        Problem::from_toml(&file(kind, &[("control", &body)])).unwrap();
    }
}

#[test]
fn a_torque_limit_is_positive_and_one_per_joint() {
    for kind in [Kind::Planar, Kind::Dh] {
        let n = kind.joints();
        for (entry, value) in [("0.0", "0.0"), ("-2.5", "-2.5"), ("0", "0")] {
            let body = format!("torque_limit = {}", gains(entry, n));
            assert_refused(
                kind,
                &[("control", &body)],
                "control.torque_limit[0]",
                value,
                "a torque limit is a finite number > 0 (N·m, joint 1)",
            );
        }
        let body = format!("torque_limit = {}", second("inf", n));
        assert_refused(kind, &[("control", &body)], "control.torque_limit[1]", "inf", "finite");
        let body = format!("torque_limit = {}", second("\"max\"", n));
        assert_refused(
            kind,
            &[("control", &body)],
            "control.torque_limit[1]",
            "\"max\"",
            "number",
        );
        let short = gains("1.0", n - 1);
        assert_refused(
            kind,
            &[("control", &format!("torque_limit = {short}"))],
            "control.torque_limit",
            &short,
            &format!("needs {n} limits, one per joint (the arm has {n} joints)"),
        );
        assert_refused(
            kind,
            &[("control", "torque_limit = 5.0")],
            "control.torque_limit",
            "5.0",
            "one per joint",
        );
        // Allowed with either kind of control.
        let limits = format!("torque_limit = {}", gains("2.5", n));
        let open = Problem::from_toml(&file(kind, &[("control", &limits)])).unwrap();
        assert_eq!(open.control().kind, ControlKind::OpenLoop);
        let mut expected = vec![1.0; n];
        expected[0] = 2.5;
        assert_eq!(open.control().torque_limit, Some(expected));
        let pd = format!(
            "kind = \"pd\"\nkp = {}\nkd = {}\n{limits}",
            gains("1.0", n),
            gains("1.0", n)
        );
        Problem::from_toml(&file(kind, &[("control", &pd)])).unwrap();
    }
}

#[test]
fn an_unknown_key_of_control_is_refused_like_any_other() {
    for kind in [Kind::Planar, Kind::Dh] {
        assert_refused(
            kind,
            &[("control", "kind = \"pd\"\nki = [1.0, 1.0]")],
            "control.ki",
            "[1.0, 1.0]",
            "an unknown key of [control]; its keys are kind, kp, kd, torque_limit",
        );
        // (serde names an unknown planar key in its section's reason.)
        for (section, body, key) in [
            ("simulation", "substep = 2", "substep"),
            ("task", "settling = 0.1", "settling"),
        ] {
            let (field, value, reason) = refusal(&file(kind, &[(section, body)]));
            assert!(field.starts_with(section), "{field}");
            assert!(
                format!("{field} = {value}: {reason}").contains(key),
                "{field} = {value}: {reason}"
            );
        }
    }
    // [control] must be a section.
    let (field, value, reason) = refusal("control = 3\n");
    assert_eq!((field.as_str(), value.as_str()), ("control", "3"), "{reason}");
    let (field, value, reason) = refusal(&format!("{DH_ARM}\ncontrol = 3\n[task]\n{DH_TASK}"));
    assert!(field.contains("control") && value == "3", "{field} = {value}: {reason}");
}

#[test]
fn a_dh_simulation_still_refuses_the_planar_keys() {
    let (field, _, reason) = refusal(&file(
        Kind::Dh,
        &[("simulation", "integrator = \"rk4\"\nfriction = [1.0]")],
    ));
    assert_eq!(field, "simulation.friction", "{reason}");
}

#[test]
fn a_common_random_numbers_refusal_names_key_and_value_once() {
    let (field, value, reason) = refusal("[disturbance]\ncommon_random_numbers = \"sometimes\"\n");
    assert_eq!(
        (field.as_str(), value.as_str()),
        ("disturbance.common_random_numbers", "\"sometimes\"")
    );
    assert!(!reason.contains("common_random_numbers"), "{reason}");
}

/// Every §8 key set, gains in all three forms, torque limits.
fn full(kind: Kind, integrator: &str, error: &str) -> String {
    let n = kind.joints();
    let mut kp = vec!["150.0".to_string(); n];
    kp[0] = "{ bounds = [50.0, 200.0], tolerance = 2.0 }".into();
    kp[1] = "{ value = 80.0, tolerance = 1.5 }".into();
    let mut kd = vec!["3.0".to_string(); n];
    kd[0] = "{ bounds = [1.0, 9.0] }".into();
    kd[n - 1] = "{ value = 0.5, tolerance = 0.01 }".into();
    let limits = (0..n).map(|j| format!("{}.5", j + 4)).collect::<Vec<_>>().join(", ");
    let control = format!(
        "kind = \"pd\"\nkp = [{}]\nkd = [{}]\ntorque_limit = [{limits}]",
        kp.join(", "),
        kd.join(", ")
    );
    let task = format!("settle = 0.125\nerror = \"{error}\"");
    let simulation = format!("dt = 0.002\nintegrator = \"{integrator}\"\nsubsteps = 4");
    file(
        kind,
        &[("task", &task), ("simulation", &simulation), ("control", &control)],
    )
}

#[test]
fn every_key_reads_as_written() {
    for kind in [Kind::Planar, Kind::Dh] {
        let n = kind.joints();
        let problem = Problem::from_toml(&full(kind, "rk4", "path-max")).unwrap();
        assert_eq!(problem.integrator(), Integrator::Rk4);
        assert_eq!(problem.substeps(), 4);
        assert_eq!(problem.settle(), 0.125);
        assert_eq!(problem.error_measure(), ErrorMeasure::PathMax);
        assert_eq!(problem.dt(), 0.002);
        let motion = match kind {
            Kind::Planar => 500,
            Kind::Dh => 250,
        };
        assert_eq!(problem.steps(), motion);
        assert_eq!(problem.hold_steps(), 63, "round(0.125 / 0.002) = round(62.5)");
        assert_eq!(problem.total_steps(), motion + 63);
        let control = problem.control();
        assert_eq!(control.kind, ControlKind::Pd);
        assert_eq!(control.kp.len(), n);
        assert_eq!(
            control.kp[0],
            Param::Design {
                bounds: [50.0, 200.0],
                tolerance: 2.0
            }
        );
        assert_eq!(
            control.kp[1],
            Param::Fixed {
                value: 80.0,
                tolerance: 1.5
            }
        );
        assert_eq!(
            control.kd[0],
            Param::Design {
                bounds: [1.0, 9.0],
                tolerance: 0.0
            }
        );
        assert_eq!(
            control.kd[1],
            if n == 2 {
                Param::Fixed {
                    value: 0.5,
                    tolerance: 0.01,
                }
            } else {
                Param::Fixed {
                    value: 3.0,
                    tolerance: 0.0,
                }
            }
        );
        let limits: Vec<f64> = (0..n).map(|j| j as f64 + 4.5).collect();
        assert_eq!(control.torque_limit.as_deref(), Some(limits.as_slice()));
    }
}

#[test]
fn a_problem_with_every_key_reads_back_from_its_toml_and_its_json() {
    for kind in [Kind::Planar, Kind::Dh] {
        for &integrator in Integrator::ALL {
            for &error in ErrorMeasure::ALL {
                let text = full(kind, integrator.name(), error.name());
                let problem = Problem::from_toml(&text).unwrap();
                assert_eq!((problem.integrator(), problem.error_measure()), (integrator, error));
                let toml = problem.to_toml();
                assert_eq!(Problem::from_toml(&toml).unwrap(), problem, "{toml}");
                let json = problem.to_json();
                assert_eq!(Problem::from_json(&json).unwrap(), problem, "{json}");
                // As result.json holds it: through JSON text.
                let again: serde_json::Value = serde_json::from_str(&json.to_string()).unwrap();
                assert_eq!(Problem::from_json(&again).unwrap(), problem);
                // Serialize (the planar kind's serde) writes the same.
                assert_eq!(serde_json::to_value(&problem).unwrap(), json);
            }
        }
        // Open loop with limits, and names as written.
        let open = Problem::from_toml(&file(
            kind,
            &[(
                "control",
                &format!("kind = \"open-loop\"\ntorque_limit = {}", gains("3.0", kind.joints())),
            )],
        ))
        .unwrap();
        assert_eq!(Problem::from_toml(&open.to_toml()).unwrap(), open);
        assert_eq!(Problem::from_json(&open.to_json()).unwrap(), open);
        let json = open.to_json();
        assert_eq!(json["control"]["kind"], "open-loop");
        assert_eq!(json["simulation"]["integrator"], "euler");
        assert_eq!(json["task"]["error"], "final");
    }
}

#[test]
fn a_file_without_the_new_keys_reads_to_the_defaults() {
    let defaults = |problem: &Problem| {
        assert_eq!(problem.control(), &Control::default());
        assert_eq!(
            Control::default(),
            Control {
                kind: ControlKind::OpenLoop,
                kp: Vec::new(),
                kd: Vec::new(),
                torque_limit: None,
            }
        );
        assert_eq!(problem.integrator(), Integrator::Euler);
        assert_eq!(problem.substeps(), 1);
        assert_eq!(problem.settle(), 0.0);
        assert_eq!(problem.error_measure(), ErrorMeasure::Final);
        assert_eq!(problem.hold_steps(), 0);
        assert_eq!(problem.total_steps(), problem.steps());
    };
    let explicit_defaults = [
        ("task", "settle = 0.0\nerror = \"final\""),
        ("simulation", "integrator = \"euler\"\nsubsteps = 1"),
        ("control", "kind = \"open-loop\""),
    ];

    // Planar: today's default problem and the built-in cases.
    let planar = Problem::from_toml("").unwrap();
    defaults(&planar);
    assert_eq!(planar, Problem::Planar(PlanarProblem::default()));
    assert_eq!(planar.noise_factor_count(), 4);
    assert_eq!(planar.noise_factor_names(), ["l1", "l2", "m1", "m2"]);
    assert_eq!(planar.variable_names(), ["l1", "l2", "m1", "m2"]);
    assert!(!planar.is_deterministic());
    assert_eq!(
        Problem::from_toml(&file(Kind::Planar, &explicit_defaults)).unwrap(),
        planar
    );
    assert_eq!(PlanarProblem::from_toml("").unwrap(), PlanarProblem::default());
    for name in robopt_protocol::paper::case_names() {
        let case = robopt_protocol::paper::case(&name).unwrap();
        defaults(&case);
        assert_eq!(Problem::from_toml(&case.to_toml()).unwrap(), case, "{name}");
        assert_eq!(case.is_deterministic(), name.starts_with("det-"), "{name}");
    }

    // DH: the base file and every example, with and without the explicit
    // defaults.
    let dh = Problem::from_toml(&file(Kind::Dh, &[])).unwrap();
    defaults(&dh);
    assert_eq!(Problem::from_toml(&file(Kind::Dh, &explicit_defaults)).unwrap(), dh);
    assert_eq!(dh.variable_names(), ["a2"]);
    assert_eq!(dh.noise_factor_names(), ["a2", "m3"]);
    assert_eq!(dh.noise_factor_count(), 2);
    assert_eq!(Problem::from_toml(&dh.to_toml()).unwrap(), dh);

    let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut seen = 0;
    for entry in std::fs::read_dir(&examples).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let problem = Problem::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            // The examples written before the keys of §8 read to their
            // defaults; those that set them (ur5-like-6r-pd.toml) round-trip.
            let text = std::fs::read_to_string(&path).unwrap();
            if !["[control]", "integrator", "settle", "error ="]
                .iter()
                .any(|k| text.contains(k))
            {
                defaults(&problem);
            }
            assert_eq!(
                Problem::from_toml(&problem.to_toml()).unwrap(),
                problem,
                "{}",
                path.display()
            );
            assert_eq!(
                Problem::from_json(&problem.to_json()).unwrap(),
                problem,
                "{}",
                path.display()
            );
            seen += 1;
        }
    }
    assert!(seen >= 5, "examples in {}", examples.display());
}

#[test]
fn the_gains_follow_the_arm_in_the_design_vector_and_the_noise_factors() {
    // Planar: kp1 designed and toleranced, kp2 fixed; kd1 fixed and
    // toleranced, kd2 designed.
    let control = "kind = \"pd\"\n\
        kp = [{ bounds = [50.0, 150.0], tolerance = 2.0 }, 30.0]\n\
        kd = [{ value = 4.0, tolerance = 0.1 }, { bounds = [1.0, 5.0] }]";
    let planar = Problem::from_toml(&file(Kind::Planar, &[("control", control)])).unwrap();
    assert_eq!(planar.variable_names(), ["l1", "l2", "m1", "m2", "kp1", "kd2"]);
    let variables = planar.variables();
    assert_eq!(variables[4], ("kp1".to_string(), "N·m/rad", [50.0, 150.0]));
    assert_eq!(variables[5], ("kd2".to_string(), "N·m·s/rad", [1.0, 5.0]));
    assert_eq!(planar.noise_factor_names(), ["l1", "l2", "m1", "m2", "kp1", "kd1"]);
    assert_eq!(planar.noise_factor_count(), 6);

    // A deterministic planar arm with a toleranced gain is no longer
    // deterministic.
    let still = [
        ("tolerance", "l1 = 0.0\nl2 = 0.0\nm1 = 0.0\nm2 = 0.0"),
        ("disturbance", "torque_sigma = [0.0, 0.0]"),
    ];
    let exact = Problem::from_toml(&file(
        Kind::Planar,
        &[
            still[0],
            still[1],
            ("control", "kind = \"pd\"\nkp = [10.0, 10.0]\nkd = [1.0, 1.0]"),
        ],
    ))
    .unwrap();
    assert!(exact.is_deterministic());
    assert_eq!(
        exact.noise_factor_count(),
        4,
        "the planar arm's four factors always count"
    );
    let toleranced = Problem::from_toml(&file(
        Kind::Planar,
        &[
            still[0],
            still[1],
            (
                "control",
                "kind = \"pd\"\nkp = [10.0, 10.0]\nkd = [1.0, { value = 1.0, tolerance = 0.1 }]",
            ),
        ],
    ))
    .unwrap();
    assert!(!toleranced.is_deterministic());
    assert_eq!(toleranced.noise_factor_names(), ["l1", "l2", "m1", "m2", "kd2"]);

    // DH: a2 (designed, toleranced) and m3 (toleranced) of the arm, then
    // kp1 (designed, toleranced), kp3 (toleranced), kd2 (designed), kd3
    // (designed, toleranced).
    let control = "kind = \"pd\"\n\
        kp = [{ bounds = [100.0, 300.0], tolerance = 3.0 }, 200.0, { value = 50.0, tolerance = 1.0 }]\n\
        kd = [5.0, { bounds = [1.0, 4.0] }, { bounds = [0.5, 2.0], tolerance = 0.05 }]";
    let dh = Problem::from_toml(&file(Kind::Dh, &[("control", control)])).unwrap();
    assert_eq!(dh.variable_names(), ["a2", "kp1", "kd2", "kd3"]);
    assert_eq!(dh.noise_factor_names(), ["a2", "m3", "kp1", "kp3", "kd3"]);
    assert_eq!(dh.noise_factor_count(), 5);
    let Problem::Dh(chain) = &dh else { unreachable!() };
    let variables = chain.variables();
    let gain = &variables[1];
    assert_eq!((gain.key, gain.link, gain.bounds), (Key::Kp, 0, [100.0, 300.0]));
    let gain = &variables[3];
    assert_eq!((gain.key, gain.link, gain.bounds), (Key::Kd, 2, [0.5, 2.0]));
    let factors = chain.noise_factors();
    assert_eq!(
        factors.iter().map(|f| (f.key, f.link, f.tolerance)).collect::<Vec<_>>(),
        [
            (Key::A, 1, 1e-4),
            (Key::M, 2, 1e-3),
            (Key::Kp, 0, 3.0),
            (Key::Kp, 2, 1.0),
            (Key::Kd, 2, 0.05)
        ]
    );
    assert_eq!(
        chain.param(Key::Kd, 1),
        Some(&Param::Design {
            bounds: [1.0, 4.0],
            tolerance: 0.0
        })
    );
    assert_eq!(chain.param(Key::A, 1), Some(&chain.arm.links[1].a));
    assert_eq!(chain.param(Key::Kp, 3), None);
    let units: Vec<_> = dh.variables().into_iter().map(|(_, unit, _)| unit).collect();
    assert_eq!(units, ["m", "N·m/rad", "N·m·s/rad", "N·m·s/rad"]);
}

#[test]
fn the_keys_of_the_gains_are_named_but_no_link_keys() {
    assert_eq!(Key::ALL.len(), 5);
    assert!(!Key::ALL.iter().any(|k| k.is_gain()));
    assert_eq!((Key::Kp.name(), Key::Kp.unit()), ("kp", "N·m/rad"));
    assert_eq!((Key::Kd.name(), Key::Kd.unit()), ("kd", "N·m·s/rad"));
    assert_eq!(Key::from_name("kd"), Some(Key::Kd));
    assert_eq!(Key::from_name("alpha"), Some(Key::Alpha));
    for &kind in ControlKind::ALL {
        assert_eq!(ControlKind::from_name(kind.name()), Some(kind));
    }
    for &integrator in Integrator::ALL {
        assert_eq!(Integrator::from_name(integrator.name()), Some(integrator));
    }
    for &error in ErrorMeasure::ALL {
        assert_eq!(ErrorMeasure::from_name(error.name()), Some(error));
    }
    assert_eq!(
        Integrator::ALL.iter().map(|i| i.name()).collect::<Vec<_>>(),
        ["euler", "semi-implicit", "rk4"]
    );
    assert_eq!(
        ErrorMeasure::ALL.iter().map(|e| e.name()).collect::<Vec<_>>(),
        ["final", "path-rms", "path-max", "spread"]
    );
    assert_eq!(ControlKind::from_name("PD"), None);
}

#[test]
fn the_planar_robust_section_is_checked_with_the_gains_factor_count() {
    // 4 factors: the L8, 8 runs × 8192 replicates = 65536 simulations, the
    // most a cost may take; a toleranced gain makes it the L16's 16 runs.
    let robust = ("robust", "replicates = 8192");
    Problem::from_toml(&file(Kind::Planar, &[robust])).unwrap();
    let control = (
        "control",
        "kind = \"pd\"\nkp = [{ value = 10.0, tolerance = 1.0 }, 10.0]\nkd = [1.0, 1.0]",
    );
    let (field, value, reason) = refusal(&file(Kind::Planar, &[control, robust]));
    assert_eq!(
        (field.as_str(), value.as_str()),
        ("robust.replicates", "8192"),
        "{reason}"
    );
    assert!(reason.contains("16 runs"), "{reason}");
    // Fixed gains leave the factors as they were.
    let fixed = ("control", "kind = \"pd\"\nkp = [10.0, 10.0]\nkd = [1.0, 1.0]");
    Problem::from_toml(&file(Kind::Planar, &[fixed, robust])).unwrap();
}

#[test]
fn a_design_vector_holds_at_most_35_variables() {
    let link = "a = { bounds = [0.1, 0.2] }\nd = { bounds = [0.1, 0.2] }\nalpha = { bounds = [0.0, 1.0] }\n\
        theta = { bounds = [0.0, 1.0] }\nm = { bounds = [1.0, 2.0] }\nradius = 0.02\n";
    let arm = format!("[arm]\nkind = \"dh\"\n{}", format!("\n[[arm.link]]\n{link}").repeat(7));
    let zeros = format!("[{}]", ["0.0"; 7].join(", "));
    let ones = format!("[{}]", ["0.5"; 7].join(", "));
    let base = format!("{arm}\n[task]\nstart_q = {zeros}\ndestination_q = {ones}\n");
    let problem = Problem::from_toml(&base).unwrap();
    assert_eq!(problem.variables().len(), 35);
    let seven = |first: &str| {
        let mut entries = ["1.0"; 7];
        entries[0] = first;
        format!("[{}]", entries.join(", "))
    };
    let text = format!(
        "{base}\n[control]\nkind = \"pd\"\nkp = {}\nkd = {}\n",
        seven("{ bounds = [1.0, 2.0] }"),
        seven("1.0")
    );
    let (field, value, reason) = refusal(&text);
    assert_eq!(field, "arm.link and control", "{reason}");
    assert!(
        value.starts_with("36 design variables (a1, a2,") && value.ends_with("m7, kp1)"),
        "{value}"
    );
    assert!(reason.contains("at most 35"), "{reason}");
}
