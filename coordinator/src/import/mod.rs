//! Problem files from other formats: a serial chain of a URDF robot
//! (`robopt import urdf`).

pub mod urdf;

use std::fmt::Write as _;

use urdf::Imported;

/// Motion of the task stub per joint, rad: a small move inside the limits.
const STUB_MOVE_RAD: f64 = 0.3;

/// Below this a written number is taken as rounding noise of the frame
/// arithmetic (m, kg, kg·m², rad): `0.7 − 0.4` is written 0.3, `1e-17` is
/// written 0.
const NOISE: f64 = 1e-15;

/// A number as TOML reads it: the fewest significant digits that are within
/// `1e-13·|x| + NOISE` of it.
fn num(x: f64) -> String {
    let tolerance = 1e-13 * x.abs() + NOISE;
    if !x.is_finite() || x.abs() <= NOISE {
        return if x.is_finite() {
            "0.0".to_string()
        } else {
            format!("{x:?}")
        };
    }
    let short = (0..17)
        .map(|digits| format!("{x:.digits$e}"))
        .find(|s| s.parse::<f64>().is_ok_and(|y| (y - x).abs() <= tolerance))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(x);
    let s = format!("{short:?}");
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

fn list(values: &[f64]) -> String {
    format!("[{}]", values.iter().map(|&v| num(v)).collect::<Vec<_>>().join(", "))
}

/// q_s = 0 (or the nearest point of the limits) and q_f a move of
/// [`STUB_MOVE_RAD`] per joint, towards the larger room, inside the limits.
fn task_stub(imported: &Imported) -> (Vec<f64>, Vec<f64>) {
    imported
        .links
        .iter()
        .map(|link| {
            let [lo, hi] = link
                .joint_limits
                .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
            let margin = 0.05 * (hi - lo);
            let start = 0.0f64.clamp(lo + margin, hi - margin);
            let step = if hi - start >= start - lo {
                STUB_MOVE_RAD
            } else {
                -STUB_MOVE_RAD
            };
            let end = (start + step).clamp(lo + margin, hi - margin);
            (start, end)
        })
        .unzip()
}

/// The problem file of an imported chain: complete and commented, every
/// parameter fixed as the URDF gives it, a joint-space task stub and the
/// study's disturbance, so that `robopt cost --problem FILE` works at once.
///
/// `friction`: where the URDF's damping needs more than one substep of
/// `dt` for the integration to be stable, that figure (`dt·λmax(M⁻¹B)`
/// at its largest over the sampled configurations), the joint and the
/// substeps written.
pub fn problem_toml(imported: &Imported, source: &str, friction: Option<(f64, usize, u32)>) -> String {
    let mut t = String::new();
    let n = imported.links.len();
    let _ = writeln!(
        t,
        "# A robopt problem file written by `robopt import urdf` from {source}\n\
         # (robot {:?}), the chain from link {:?} to link {:?}: {n} revolute joints.\n\
         #\n\
         # The joint coordinates are the URDF's: q = 0 is its zero and each joint\n\
         # turns in its direction, so limits, trajectories and recorded data carry\n\
         # over. The standard DH parameters (docs/model.md §7) follow from the\n\
         # joint axes at q = 0; [arm] base places DH frame 0 in the root link's\n\
         # frame, which is the world here: gravity and every position are in it.\n\
         # Each link's body is its joint's child link with everything fixed to it\n\
         # (and subtrees off the chain, locked at q = 0), as one explicit body in\n\
         # its DH frame. Over 64 configurations across the joints' limits the\n\
         # DH model puts the tool within {:.1e} m of the URDF's tip link origin.",
        imported.robot, imported.root, imported.tip, imported.check_m
    );
    for note in &imported.snapped {
        let _ = writeln!(t, "# Note: {note}.");
    }
    if !imported.locked.is_empty() {
        let _ = writeln!(
            t,
            "# Locked at 0 and merged into the link they hang from: {}.",
            imported.locked.join(", ")
        );
    }
    let _ = writeln!(
        t,
        "#\n# Every parameter is fixed: make some design variables, with tolerances,\n\
         # e.g. a = {{ bounds = [0.35, 0.5], tolerance = 1e-4 }}, then\n\
         #   robopt cost --problem THIS.toml\n\
         #   robopt run --problem THIS.toml\n"
    );
    let _ = writeln!(t, "[arm]\nkind = \"dh\"");
    let _ = writeln!(
        t,
        "base = {{ xyz = {}, rpy = {} }}   # DH frame 0 in the world (the root link's frame)",
        list(&imported.base_xyz),
        list(&imported.base_rpy)
    );
    let _ = writeln!(t, "gravity = [0.0, 0.0, -9.81]   # in the world, m/s² (URDF: z up)");
    let _ = writeln!(
        t,
        "tool = {}   # the origin of link {:?} in frame {n}, m",
        list(&imported.tool),
        imported.tip
    );
    for (i, link) in imported.links.iter().enumerate() {
        let _ = writeln!(
            t,
            "\n[[arm.link]]   # link {}: joint {:?}, moving {}",
            i + 1,
            link.joint,
            link.links.join(", ")
        );
        let _ = writeln!(t, "a = {}", num(link.a));
        let _ = writeln!(t, "d = {}", num(link.d));
        let _ = writeln!(t, "alpha = {}", num(link.alpha));
        let _ = writeln!(t, "theta = {}", num(link.theta));
        let _ = writeln!(t, "m = {}", num(link.mass));
        let _ = writeln!(
            t,
            "inertia_mass = {}   # the inertia below is at this mass (it scales with m if m becomes a variable)",
            num(link.mass)
        );
        let _ = writeln!(t, "com = {}   # m, in frame {}", list(&link.com), i + 1);
        let _ = writeln!(
            t,
            "inertia = {}   # [ixx, iyy, izz, ixy, ixz, iyz] about the com, kg·m²",
            list(&link.inertia)
        );
        let _ = writeln!(t, "friction = {}   # <dynamics damping>, N·m·s/rad", num(link.friction));
        if let Some(limits) = link.joint_limits {
            let _ = writeln!(t, "joint_limits = {}   # <limit lower upper>, rad", list(&limits));
        }
    }
    let (start, destination) = task_stub(imported);
    let _ = writeln!(
        t,
        "\n[task]   # a stub: a small joint-space move inside the limits; give your own\n\
         trajectory = \"quintic\"\n\
         duration = 1.0\n\
         start_q = {}\n\
         destination_q = {}",
        list(&start),
        list(&destination)
    );
    let _ = writeln!(
        t,
        "\n[disturbance]   # the study's AR(1) torque disturbance on every joint\n\
         torque_sigma = {}\n\
         phi = 0.8",
        list(&vec![0.01; n])
    );
    let _ = writeln!(t, "\n[simulation]\ndt = 0.001");
    if let Some((figure, joint, substeps)) = friction {
        let _ = writeln!(
            t,
            "# The URDF's damping on joint {joint} makes dt·λmax(M⁻¹B) = {figure:.3} somewhere in the joints'\n\
             # range, and Euler diverges above 2: {substeps} substeps of dt/{substeps} keep it at most 1.\n\
             substeps = {substeps}"
        );
    }
    t
}
