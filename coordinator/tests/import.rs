//! `robopt import urdf`: URDFs written here, each imported and held against
//! the same arm written by hand in DH (the same joint coordinates, the same
//! motion, the same torques), and the refusals of what is not a chain.

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn robopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robopt"))
        .args(args)
        .output()
        .expect("robopt starts")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn json(output: &Output) -> Value {
    assert!(output.status.success(), "robopt failed: {}", stderr(output));
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

/// A link of a test URDF: its inertial (mass, com and inertia in the link's
/// frame, the inertia diagonal in a frame turned by `rpy`).
struct Inertial {
    mass: f64,
    com: [f64; 3],
    rpy: [f64; 3],
    diagonal: [f64; 3],
}

fn link(name: &str, inertial: Option<&Inertial>) -> String {
    match inertial {
        None => format!("  <link name=\"{name}\"/>\n"),
        Some(i) => format!(
            "  <link name=\"{name}\">\n    <inertial>\n      <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\n      \
             <mass value=\"{}\"/>\n      <inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/>\n    \
             </inertial>\n  </link>\n",
            i.com[0], i.com[1], i.com[2], i.rpy[0], i.rpy[1], i.rpy[2], i.mass, i.diagonal[0], i.diagonal[1], i.diagonal[2]
        ),
    }
}

#[allow(clippy::too_many_arguments)]
fn joint(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
    extra: &str,
) -> String {
    format!(
        "  <joint name=\"{name}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    \
         <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\n    <axis xyz=\"{} {} {}\"/>\n{extra}  </joint>\n",
        xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2], axis[0], axis[1], axis[2]
    )
}

fn robot(name: &str, body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"{name}\">\n{body}</robot>\n")
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn import(dir: &Path, urdf: &str, tip: &str, extra: &[&str]) -> String {
    let out = dir.join(format!("{tip}.toml"));
    let mut args = vec![
        "import",
        "urdf",
        urdf,
        "--tip",
        tip,
        "--out",
        out.to_str().unwrap(),
        "--force",
    ];
    args.extend_from_slice(extra);
    let output = robopt(&args);
    assert!(output.status.success(), "import: {}", stderr(&output));
    assert!(
        String::from_utf8_lossy(&output.stdout).contains("wrote"),
        "{:?}",
        output.stdout
    );
    std::fs::read_to_string(&out).unwrap()
}

/// The problem with link 1's mass a design variable (so that `simulate
/// --design` takes it), and its value.
fn first_mass_a_variable(text: &str) -> (String, String) {
    let start = text.find("\nm = ").expect("a link mass") + 5;
    let end = start + text[start..].find('\n').unwrap();
    let value: String = text[start..end].split_whitespace().next().unwrap().to_string();
    let mass: f64 = value.parse().unwrap();
    let link_rest = &text[end..text[end..].find("\n[").map_or(text.len(), |e| end + e)];
    let at = if link_rest.contains("inertia_mass") {
        String::new()
    } else {
        format!("\ninertia_mass = {value}")
    };
    let variable = format!(
        "{{ bounds = [{:?}, {:?}], tolerance = 0.01 }}{at}",
        mass / 2.0,
        mass * 2.0
    );
    (format!("{}{variable}{}", &text[..start], &text[end..]), value)
}

/// The same joint-space motion with the disturbance off in both files, and
/// the simulate outputs of both: final point, final q, and the torques along
/// the way (the trajectory CSV's tau columns).
fn same_motion(dir: &Path, imported: &str, by_hand: &str, q_from: &[f64], q_to: &[f64], tolerance: f64) {
    let n = q_from.len();
    let task = |text: &str| -> String {
        let start = text.find("[task]").unwrap();
        let end = text[start..].find("\n[disturbance]").map_or(text.len(), |e| start + e);
        let list = |q: &[f64]| q.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ");
        let task = format!(
            "[task]\ntrajectory = \"quintic\"\nduration = 0.4\nstart_q = [{}]\ndestination_q = [{}]\n",
            list(q_from),
            list(q_to)
        );
        let text = format!("{}{task}{}", &text[..start], &text[end..]);
        // No disturbance, so the torques are the commanded ones.
        text.replace(
            &format!("torque_sigma = [{}]", vec!["0.01"; n].join(", ")),
            &format!("torque_sigma = [{}]", vec!["0.0"; n].join(", ")),
        )
    };
    let files = [("imported.toml", task(imported)), ("by-hand.toml", task(by_hand))];
    let mut outputs = Vec::new();
    for (name, text) in &files {
        let (text, mass) = first_mass_a_variable(text);
        let file = write(dir, name, &text);
        let csv = dir.join(format!("{name}.csv"));
        let value = json(&robopt(&[
            "simulate",
            "--problem",
            &file,
            "--json",
            "--design",
            &mass,
            "--trajectory-csv",
            csv.to_str().unwrap(),
        ]));
        let rows: Vec<Vec<f64>> = std::fs::read_to_string(&csv)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect())
            .collect();
        outputs.push((value, rows));
    }
    let numbers = |v: &Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    for key in ["final_position", "final_q", "desired_point"] {
        let (a, b) = (numbers(&outputs[0].0[key]), numbers(&outputs[1].0[key]));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= tolerance, "{key}: {a:?} vs {b:?}");
        }
    }
    // τ1 … τn of every step (columns 1 + 2n … 3n).
    let (a, b) = (&outputs[0].1, &outputs[1].1);
    assert_eq!(a.len(), b.len());
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.iter().zip(b).take(a.len() - 1) {
        for j in 0..n {
            let (x, y) = (ra[1 + 2 * n + j], rb[1 + 2 * n + j]);
            worst = worst.max((x - y).abs() / (1.0 + y.abs()));
        }
    }
    assert!(worst <= tolerance, "torques differ by {worst:e}");
}

const ROD1: Inertial = Inertial {
    mass: 2.0,
    com: [0.2, 0.0, 0.0],
    rpy: [0.0, 0.0, 0.0],
    diagonal: [0.001, 0.0277, 0.0277],
};
const ROD2: Inertial = Inertial {
    mass: 1.2,
    com: [0.15, 0.0, 0.0],
    rpy: [0.0, 0.0, 0.0],
    diagonal: [0.0008, 0.0095, 0.0095],
};

#[test]
fn a_planar_2r_imports_as_its_dh_arm() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let mut body = String::new();
    body += &link("base", None);
    body += &link("upper", Some(&ROD1));
    body += &link("fore", Some(&ROD2));
    body += &link("tip", None);
    let limit =
        "    <limit lower=\"-2.5\" upper=\"2.5\" effort=\"50\" velocity=\"3\"/>\n    <dynamics damping=\"2.0\"/>\n";
    body += &joint(
        "shoulder",
        "revolute",
        "base",
        "upper",
        [0.0; 3],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    body += &joint(
        "elbow",
        "revolute",
        "upper",
        "fore",
        [0.4, 0.0, 0.0],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    body += &joint(
        "tool",
        "fixed",
        "fore",
        "tip",
        [0.3, 0.0, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
        "",
    );
    let urdf = write(dir, "2r.urdf", &robot("two", &body));
    let imported = import(dir, &urdf, "tip", &[]);
    assert!(
        imported.contains("a = 0.4\n") && imported.contains("a = 0.3\n"),
        "{imported}"
    );
    assert!(imported.contains("joint_limits = [-2.5, 2.5]") && imported.contains("friction = 2.0"));
    // With one variable it costs at once.
    let (text, mass) = first_mass_a_variable(&imported);
    let file = write(dir, "as-is.toml", &text);
    let cost = json(&robopt(&["cost", "--problem", &file, "--design", &mass, "--json"]));
    assert!(
        cost["cost"].as_f64().is_some_and(|c| c > 0.0 && c.is_finite()),
        "{cost}"
    );
    let by_hand = r#"
[arm]
kind = "dh"
gravity = [0.0, 0.0, -9.81]

[[arm.link]]
a = 0.4
m = 2.0
com = [-0.2, 0.0, 0.0]
inertia = [0.001, 0.0277, 0.0277, 0.0, 0.0, 0.0]
friction = 2.0

[[arm.link]]
a = 0.3
m = 1.2
com = [-0.15, 0.0, 0.0]
inertia = [0.0008, 0.0095, 0.0095, 0.0, 0.0, 0.0]
friction = 2.0

[task]

[disturbance]
torque_sigma = [0.01, 0.01]
"#;
    same_motion(dir, &imported, by_hand, &[0.1, 0.6], &[0.8, -0.2], 1e-12);
}

#[test]
fn a_6r_with_offsets_rotated_origins_and_a_tool_imports_as_its_dh_arm() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    // A UR5-like arm: (a, d, alpha, theta) per link.
    let dh = [
        (0.0, 0.089159, std::f64::consts::FRAC_PI_2, 0.0),
        (-0.425, 0.0, 0.0, 0.0),
        (-0.39225, 0.0, 0.0, 0.0),
        (0.0, 0.10915, std::f64::consts::FRAC_PI_2, 0.0),
        (0.0, 0.09465, -std::f64::consts::FRAC_PI_2, 0.0),
        (0.0, 0.0823, 0.0, 0.0),
    ];
    // θ offsets too, so that the URDF's zero is not DH's.
    let dh = dh.map(|(a, d, alpha, theta): (f64, f64, f64, f64)| (a, d, alpha, theta + 0.1 * a.signum()));
    let masses = [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879];
    // Each URDF link frame is the DH frame i turned by an arbitrary rotation
    // `twist` (the joint axis, z of frame i−1, then appears as another
    // axis), with the inertial given in that turned frame: the same arm.
    let twists: [[f64; 3]; 7] = [
        [0.0, 0.0, 0.0],
        [0.3, -0.2, 0.9],
        [-1.1, 0.4, 0.2],
        [0.5, 0.5, -0.5],
        [0.0, 1.2, 0.0],
        [2.0, -0.3, 0.1],
        [0.2, 0.2, 0.2],
    ];
    let rot = |rpy: [f64; 3]| {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    };
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    };
    let t = |a: [[f64; 3]; 3]| -> [[f64; 3]; 3] { std::array::from_fn(|i| std::array::from_fn(|j| a[j][i])) };
    let apply =
        |a: [[f64; 3]; 3], v: [f64; 3]| -> [f64; 3] { std::array::from_fn(|i| (0..3).map(|k| a[i][k] * v[k]).sum()) };
    let rpy_of = |r: [[f64; 3]; 3]| -> [f64; 3] {
        [
            r[2][1].atan2(r[2][2]),
            (-r[2][0]).atan2((r[0][0].powi(2) + r[1][0].powi(2)).sqrt()),
            r[1][0].atan2(r[0][0]),
        ]
    };
    // URDF link k's frame at q = 0 is U_k = F_{k−1} · Rz(θ_k) · W_k: on
    // joint k's axis (z of DH frame k−1), turned by an arbitrary W_k. Joint
    // k's origin is U_{k−1}⁻¹ U_k = W_{k−1}ᵀ · Tz(d_{k−1}) Tx(a_{k−1})
    // Rx(α_{k−1}) · Rz(θ_k) · W_k (for k = 1: Rz(θ_1) W_1), its axis
    // W_kᵀ e_z; the tip hangs on a fixed joint W_nᵀ Tz(d_n) Tx(a_n) Rx(α_n).
    let rz = |x: f64| rot([0.0, 0.0, x]);
    let rx = |x: f64| rot([x, 0.0, 0.0]);
    let mut body = link("base", None);
    let mut by_hand = String::from("[arm]\nkind = \"dh\"\ngravity = [0.0, 0.0, -9.81]\n");
    let limit =
        "    <limit lower=\"-3.0\" upper=\"3.0\" effort=\"100\" velocity=\"3\"/>\n    <dynamics damping=\"0.5\"/>\n";
    for k in 1..=6 {
        let (a, d, alpha, theta) = dh[k - 1];
        let w = rot(twists[k]);
        // Link k's body, in DH frame k: a com off the link, a turned
        // principal frame; in U_k: c_U = W_kᵀ ((a, 0, d) + Rx(α) c).
        let com = [0.03 * k as f64, -0.02, 0.06 - 0.01 * k as f64];
        let diagonal = [0.01 + 0.002 * k as f64, 0.02, 0.015];
        let principal = rot([0.1 * k as f64, -0.2, 0.3]);
        let rc = apply(rx(alpha), com);
        let com_urdf = apply(t(w), [a + rc[0], rc[1], d + rc[2]]);
        let rpy_urdf = rpy_of(mul(t(w), mul(rx(alpha), principal)));
        body += &link(
            &format!("l{k}"),
            Some(&Inertial {
                mass: masses[k - 1],
                com: com_urdf,
                rpy: rpy_urdf,
                diagonal,
            }),
        );
        let (xyz, r) = if k == 1 {
            ([0.0; 3], mul(rz(theta), w))
        } else {
            let (pa, pd, palpha, _) = dh[k - 2];
            let prev = rot(twists[k - 1]);
            (
                apply(t(prev), [pa, 0.0, pd]),
                mul(t(prev), mul(rx(palpha), mul(rz(theta), w))),
            )
        };
        let parent = if k == 1 {
            "base".to_string()
        } else {
            format!("l{}", k - 1)
        };
        body += &joint(
            &format!("j{k}"),
            "revolute",
            &parent,
            &format!("l{k}"),
            xyz,
            rpy_of(r),
            apply(t(w), [0.0, 0.0, 1.0]),
            limit,
        );
        // The same link by hand in DH.
        let inertia: [[f64; 3]; 3] = std::array::from_fn(|p| {
            std::array::from_fn(|q| (0..3).map(|j| principal[p][j] * diagonal[j] * principal[q][j]).sum())
        });
        let _ = write!(
            by_hand,
            "\n[[arm.link]]\na = {a:?}\nd = {d:?}\nalpha = {alpha:?}\ntheta = {theta:?}\nm = {}\ncom = [{:?}, {:?}, {:?}]\n\
             inertia = [{:?}, {:?}, {:?}, {:?}, {:?}, {:?}]\nfriction = 0.5\njoint_limits = [-3.0, 3.0]\n",
            masses[k - 1], com[0], com[1], com[2], inertia[0][0], inertia[1][1], inertia[2][2], inertia[0][1], inertia[0][2], inertia[1][2]
        );
    }
    let (a, d, alpha, _) = dh[5];
    let w = rot(twists[6]);
    body += &link("flange", None);
    body += &joint(
        "flange",
        "fixed",
        "l6",
        "flange",
        apply(t(w), [a, 0.0, d]),
        rpy_of(mul(t(w), rx(alpha))),
        [1.0, 0.0, 0.0],
        "",
    );
    by_hand += "\n[task]\n\n[disturbance]\ntorque_sigma = [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]\n";
    let urdf = write(dir, "6r.urdf", &robot("six", &body));
    let imported = import(dir, &urdf, "flange", &[]);
    assert!(imported.contains("within "), "{imported}");
    same_motion(
        dir,
        &imported,
        &by_hand,
        &[0.1, -1.2, 1.5, -1.8, -1.5, 0.2],
        &[0.6, -1.5, 1.1, -1.2, -1.2, 0.5],
        1e-9,
    );
}

#[test]
fn fixed_joints_and_a_side_branch_merge_into_their_link() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let camera = Inertial {
        mass: 0.3,
        com: [0.0, 0.0, 0.0],
        rpy: [0.0; 3],
        diagonal: [1e-4, 1e-4, 1e-4],
    };
    let finger = Inertial {
        mass: 0.2,
        com: [0.02, 0.0, 0.0],
        rpy: [0.0; 3],
        diagonal: [2e-5, 2e-5, 2e-5],
    };
    let mut body = String::new();
    for (name, inertial) in [
        ("base", None),
        ("upper", Some(&ROD1)),
        ("fore", Some(&ROD2)),
        ("camera", Some(&camera)),
        ("finger", Some(&finger)),
        ("tip", None),
    ] {
        body += &link(name, inertial);
    }
    let limit = "    <limit lower=\"-2.5\" upper=\"2.5\" effort=\"50\" velocity=\"3\"/>\n";
    body += &joint(
        "shoulder",
        "revolute",
        "base",
        "upper",
        [0.0; 3],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    body += &joint(
        "elbow",
        "revolute",
        "upper",
        "fore",
        [0.4, 0.0, 0.0],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    // A camera fixed to the upper arm, a finger off the chain on the forearm.
    body += &joint(
        "mount",
        "fixed",
        "upper",
        "camera",
        [0.2, 0.05, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
        "",
    );
    body += &joint(
        "grip",
        "revolute",
        "fore",
        "finger",
        [0.3, 0.0, 0.0],
        [0.0; 3],
        [0.0, 1.0, 0.0],
        limit,
    );
    body += &joint(
        "tool",
        "fixed",
        "fore",
        "tip",
        [0.3, 0.0, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
        "",
    );
    let urdf = write(dir, "branch.urdf", &robot("branch", &body));
    let imported = import(dir, &urdf, "tip", &[]);
    assert!(imported.contains("grip"), "the locked joint is named: {imported}");
    // Link 1 = upper + camera: m 2.3, com (2·0.2 + 0.3·0.2, 0.3·0.05)/2.3 in
    // the base; in DH frame 1 (at the elbow, x along the arm) −0.2, 0.0065….
    let merged = |m1: f64, c1: [f64; 3], i1: [f64; 3], m2: f64, c2: [f64; 3], i2: [f64; 3]| {
        let m = m1 + m2;
        let c: [f64; 3] = std::array::from_fn(|k| (m1 * c1[k] + m2 * c2[k]) / m);
        let mut inertia = [[0.0; 3]; 3];
        for (mass, com, diagonal) in [(m1, c1, i1), (m2, c2, i2)] {
            let r: [f64; 3] = std::array::from_fn(|k| com[k] - c[k]);
            let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            for p in 0..3 {
                for q in 0..3 {
                    inertia[p][q] += mass * (if p == q { rr } else { 0.0 } - r[p] * r[q]);
                }
                inertia[p][p] += diagonal[p];
            }
        }
        (m, c, inertia)
    };
    // In DH frame 1 (origin at the elbow axis, x along the arm) and frame 2
    // (at the tip): the bodies' coordinates less (0.4, 0, 0) and (0.7, 0, 0).
    let (m1, c1, i1) = merged(
        2.0,
        [-0.2, 0.0, 0.0],
        ROD1.diagonal,
        0.3,
        [-0.2, 0.05, 0.0],
        camera.diagonal,
    );
    let (m2, c2, i2) = merged(
        1.2,
        [-0.15, 0.0, 0.0],
        ROD2.diagonal,
        0.2,
        [0.02, 0.0, 0.0],
        finger.diagonal,
    );
    let by_hand = format!(
        "[arm]\nkind = \"dh\"\ngravity = [0.0, 0.0, -9.81]\n\n[[arm.link]]\na = 0.4\nm = {m1:?}\ncom = [{:?}, {:?}, {:?}]\n\
         inertia = [{:?}, {:?}, {:?}, {:?}, {:?}, {:?}]\n\n[[arm.link]]\na = 0.3\nm = {m2:?}\ncom = [{:?}, {:?}, {:?}]\n\
         inertia = [{:?}, {:?}, {:?}, {:?}, {:?}, {:?}]\n\n[task]\n\n[disturbance]\ntorque_sigma = [0.01, 0.01]\n",
        c1[0], c1[1], c1[2], i1[0][0], i1[1][1], i1[2][2], i1[0][1], i1[0][2], i1[1][2],
        c2[0], c2[1], c2[2], i2[0][0], i2[1][1], i2[2][2], i2[0][1], i2[0][2], i2[1][2],
    );
    same_motion(dir, &imported, &by_hand, &[0.1, 0.6], &[0.8, -0.2], 1e-12);
}

#[test]
fn what_is_not_a_serial_revolute_chain_is_refused_by_name_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let mut body = String::new();
    for (name, inertial) in [
        ("base", None),
        ("upper", Some(&ROD1)),
        ("fore", Some(&ROD2)),
        ("massless", None),
        ("tip", None),
    ] {
        body += &link(name, inertial);
    }
    let limit = "    <limit lower=\"-2.5\" upper=\"2.5\" effort=\"50\" velocity=\"3\"/>\n";
    body += &joint(
        "shoulder",
        "revolute",
        "base",
        "upper",
        [0.0; 3],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    body += &joint(
        "slide",
        "prismatic",
        "upper",
        "fore",
        [0.4, 0.0, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
        limit,
    );
    body += &joint(
        "wrist",
        "revolute",
        "fore",
        "massless",
        [0.3, 0.0, 0.0],
        [0.0; 3],
        [0.0, 0.0, 1.0],
        limit,
    );
    body += &joint(
        "tool",
        "fixed",
        "massless",
        "tip",
        [0.1, 0.0, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
        "",
    );
    let urdf = write(dir, "bad.urdf", &robot("bad", &body));
    let not_urdf = write(dir, "not.urdf", "<robot><link name=");
    let out = dir.join("out.toml");
    let out_arg = out.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["import", "urdf", &urdf, "--tip", "tip", "--out", out_arg],
            "\"slide\"",
        ),
        (
            vec![
                "import", "urdf", &urdf, "--tip", "upper", "--root", "fore", "--out", out_arg,
            ],
            "not below",
        ),
        (
            vec!["import", "urdf", &urdf, "--tip", "nowhere", "--out", out_arg],
            "\"nowhere\"",
        ),
        (
            vec![
                "import", "urdf", &urdf, "--tip", "massless", "--root", "fore", "--out", out_arg,
            ],
            "\"wrist\"",
        ),
        (
            vec!["import", "urdf", &not_urdf, "--tip", "tip", "--out", out_arg],
            "not a URDF",
        ),
    ] {
        let output = robopt(&args);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {}", stderr(&output));
        assert!(stderr(&output).contains(expected), "{args:?}: {}", stderr(&output));
        assert!(!out.exists(), "nothing written for {args:?}");
    }
}
