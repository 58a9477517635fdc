//! The arm moving along its task, framed to the motion, with an inset at
//! the destination at millimetre scale: the desired point, where each
//! corner run of the cost ended, and the mean of their errors (the cost).

use std::error::Error;
use std::ops::Range;
use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use robopt_protocol::{Design, PlanarProblem, Problem};
use robopt_worker::planar::cost::PlanarCost;
use robopt_worker::planar::kinematics::{forward_kinematics, inverse_kinematics};
use robopt_worker::planar::trajectory::JointTrajectory;
use robopt_worker::{mean_error, simulate, CommandPlan, Unreachable};

use super::axis::{linear_ticks, Tick};
use super::frame::{
    draw_frame, draw_legend, draw_mark, font, frame_of, legend_size, render, write_svg, Area, Chart, Drawn,
    LegendEntry, Mark, Ticked, AXIS_TITLE_PX, NOTE_PX, PALETTE, TICK_PX, TITLE_PX,
};
use crate::RunError;

/// Where the corner runs of one cost ended, beside the desired point.
#[derive(Debug, Clone, PartialEq)]
pub struct DestinationSpread {
    /// The task's destination, m.
    pub desired: [f64; 2],
    /// Where each corner run ended, in L8 row order (one run in the
    /// deterministic case), m.
    pub corner_ends: Vec<[f64; 2]>,
    /// Their distances from `desired`, m.
    pub corner_errors_m: Vec<f64>,
    /// The mean of `corner_errors_m`: the cost of the design, m.
    pub mean_error_m: f64,
    /// Where the nominal arm ended without disturbance: its own error
    /// (the drift of open loop, a controller's lag, the integrator's), m.
    pub nominal_end: [f64; 2],
    /// Its tip at every period of its run, and at its end, m.
    pub nominal_path: Vec<[f64; 2]>,
}

/// The tail of `path` (figure coordinates) inside `chart`'s ranges: the
/// points from the last one outside them on (so the line enters at the
/// edge and runs on to the end).
pub(super) fn path_tail(path: impl Iterator<Item = (f64, f64)>, x: Range<f64>, y: Range<f64>) -> Vec<(f64, f64)> {
    let path: Vec<(f64, f64)> = path.collect();
    let inside = |p: &(f64, f64)| x.contains(&p.0) && y.contains(&p.1);
    let first = path.iter().rposition(|p| !inside(p)).map_or(0, |i| i + 1);
    path[first.saturating_sub(1).min(path.len())..]
        .iter()
        .map(|&(px, py)| (px.clamp(x.start, x.end), py.clamp(y.start, y.end)))
        .collect()
}

/// The simulations of `design`'s cost under `seed`, as the cost simulates
/// them: the designs of [`PlanarCost::corner_designs`], simulation s driven
/// by its realisation of draw 0 — the common random numbers of a run, and
/// the first draw of a run that re-draws them.
pub fn destination_spread(
    problem: &PlanarProblem,
    design: &[f64],
    seed: u64,
) -> Result<DestinationSpread, Unreachable> {
    let arm = arm_design(design);
    let plan = CommandPlan::new(problem, arm)?;
    let d = &problem.disturbance;
    let mut cost = PlanarCost::new(problem, seed);
    let corners = cost.corner_arms(design);
    let outcomes: Vec<_> = corners
        .iter()
        .enumerate()
        .map(|(s, corner)| {
            let noise = (!d.is_off()).then(|| cost.realisation_of(s, 0));
            simulate(&plan, corner, noise.as_deref())
        })
        .collect();
    let corner_errors_m: Vec<f64> = outcomes.iter().map(|o| o.final_error_m).collect();
    let nominal_build = robopt_worker::planar::cost::nominal_build(problem, design).unwrap_or_default();
    let nominal_arm = robopt_worker::planar::cost::arm_of(&nominal_build, problem);
    let mut nominal_path = Vec::with_capacity(plan.steps() + 1);
    let nominal = robopt_worker::simulate_observed(&plan, &nominal_arm, None, |record| {
        nominal_path.push(forward_kinematics(nominal_arm.l1, nominal_arm.l2, record.q));
    });
    nominal_path.push(nominal.final_position);
    Ok(DestinationSpread {
        desired: problem.task.destination,
        corner_ends: outcomes.iter().map(|o| o.final_position).collect(),
        mean_error_m: mean_error(&corner_errors_m),
        corner_errors_m,
        nominal_end: nominal.final_position,
        nominal_path,
    })
}

/// Instants the arm is drawn at: t = 0, Tg/10, …, Tg.
pub(super) const POSES: usize = 11;
/// Samples of the end-effector path.
pub(super) const PATH_SAMPLES: usize = 200;

/// The nominal plan: the end-effector path and the arm (base, elbow, end)
/// at [`POSES`] instants.
struct Motion {
    path: Vec<(f64, f64)>,
    poses: Vec<[(f64, f64); 3]>,
}

fn nominal_motion(problem: &PlanarProblem, design: Design) -> Result<Motion, Unreachable> {
    let task = &problem.task;
    let ik = |label, point: [f64; 2]| {
        inverse_kinematics(design.l1, design.l2, point, task.elbow_sign).ok_or(Unreachable {
            label,
            x: point[0],
            y: point[1],
            l1: design.l1,
            l2: design.l2,
        })
    };
    let trajectory = JointTrajectory {
        start: ik("start", task.start)?,
        end: ik("destination", task.destination)?,
        duration_s: task.duration,
        law: task.trajectory,
    };
    let pose = |s: f64| {
        let q = trajectory.sample(task.duration * s).0;
        let [x, y] = forward_kinematics(design.l1, design.l2, q);
        [(0.0, 0.0), (design.l1 * q[0].cos(), design.l1 * q[0].sin()), (x, y)]
    };
    Ok(Motion {
        path: (0..=PATH_SAMPLES)
            .map(|i| pose(i as f64 / PATH_SAMPLES as f64)[2])
            .collect(),
        poses: (0..POSES).map(|i| pose(i as f64 / (POSES - 1) as f64)).collect(),
    })
}

/// The box around `points` with `margin` of its larger side added on
/// every side (at least `min_half` half-width).
pub(super) fn bounding_box(
    points: impl IntoIterator<Item = (f64, f64)>,
    margin: f64,
    min_half: f64,
) -> [Range<f64>; 2] {
    let (mut x, mut y) = (f64::INFINITY..f64::NEG_INFINITY, f64::INFINITY..f64::NEG_INFINITY);
    for (px, py) in points {
        (x.start, x.end) = (x.start.min(px), x.end.max(px));
        (y.start, y.end) = (y.start.min(py), y.end.max(py));
    }
    let side = (x.end - x.start).max(y.end - y.start).max(2.0 * min_half);
    let grow = |r: Range<f64>| {
        let half = ((r.end - r.start) / 2.0).max(min_half) + margin * side;
        let mid = (r.start + r.end) / 2.0;
        mid - half..mid + half
    };
    [grow(x), grow(y)]
}

/// `bounds` grown in one direction so that one unit is as many pixels
/// across as up on a plot of `pixels` (w, h).
pub(super) fn equal_aspect(bounds: [Range<f64>; 2], pixels: (f64, f64)) -> [Range<f64>; 2] {
    let [x, y] = bounds;
    let scale = (pixels.0 / (x.end - x.start)).min(pixels.1 / (y.end - y.start));
    let around = |r: Range<f64>, px: f64| {
        let (mid, half) = ((r.start + r.end) / 2.0, px / scale / 2.0);
        mid - half..mid + half
    };
    [around(x, pixels.0), around(y, pixels.1)]
}

pub(super) const MARGIN: i32 = 14;
pub(super) const X_LABEL_AREA: i32 = 58;
pub(super) const Y_LABEL_AREA: i32 = 74;

/// The plotting area's size on `area`, px.
pub(super) fn plot_pixels(area: &Area) -> Result<(f64, f64), Box<dyn Error>> {
    let probe = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    let (x, y) = probe.plotting_area().get_pixel_range();
    Ok(((x.end - x.start) as f64, (y.end - y.start) as f64))
}

/// The label of the tick of `ticks` nearest `v` (the tick drawn there).
pub(super) fn label_of(ticks: &[Tick], v: f64) -> String {
    ticks
        .iter()
        .min_by(|a, b| (a.value() - v).abs().total_cmp(&(b.value() - v).abs()))
        .map_or_else(String::new, |t| t.decimal())
}

/// A chart of positions on `area` with equal scales on both axes, framed
/// to `bounds`, ticks in plain decimals.
pub(super) fn position_chart<'a, 'b>(
    area: &'a Area<'b>,
    bounds: [Range<f64>; 2],
    titles: [&str; 2],
) -> Result<Chart<'a, 'b>, Box<dyn Error>> {
    let [x, y] = equal_aspect(bounds, plot_pixels(area)?);
    let (x_ticks, y_ticks) = (linear_ticks(x.start, x.end), linear_ticks(y.start, y.end));
    let values = |t: &[Tick]| t.iter().map(|t| t.value()).collect::<Vec<_>>();
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(
            Ticked::new(x, values(&x_ticks), Vec::new()),
            Ticked::new(y, values(&y_ticks), Vec::new()),
        )?;
    let x_label = |v: &f64| label_of(&x_ticks, *v);
    let y_label = |v: &f64| label_of(&y_ticks, *v);
    chart
        .configure_mesh()
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .x_desc(titles[0])
        .y_desc(titles[1])
        .label_style(font(TICK_PX))
        .axis_desc_style(font(AXIS_TITLE_PX))
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    Ok(chart)
}

/// Size of the arm figure, px.
pub const ARM_SIZE: (u32, u32) = (1240, 720);
/// Width of the arm's panel; the inset and the legend take the rest.
pub(super) const ARM_PANEL: u32 = 720;

pub(super) const LINK: RGBColor = PALETTE[0];
pub(super) const PATH: RGBColor = PALETTE[1];
pub(super) const START: RGBColor = PALETTE[2];
pub(super) const DESTINATION: RGBColor = PALETTE[3];
pub(super) const CORNER: RGBColor = PALETTE[4];
pub(super) const NOMINAL: RGBColor = RGBColor(90, 90, 90);
pub(super) const COST: RGBColor = RGBColor(120, 120, 120);

/// Millimetres from the desired point.
fn mm(p: [f64; 2], desired: [f64; 2]) -> (f64, f64) {
    ((p[0] - desired[0]) * 1e3, (p[1] - desired[1]) * 1e3)
}

/// The SVG of [`arm_motion`].
pub fn arm_motion_svg(problem: &Problem, design: &[f64], seed: u64) -> Result<String, RunError> {
    match problem {
        Problem::Planar(p) => {
            if design.len() < 4 {
                return Err(RunError::failed(format!(
                    "a planar design has at least 4 values, not {}",
                    design.len()
                )));
            }
            planar_motion_svg(p, design, seed)
        }
        Problem::Dh(p) => super::chain_arm::chain_motion_svg(p, design, seed),
    }
}

/// l1, l2, m1, m2 of a planar design vector (its first four values).
fn arm_design(design: &[f64]) -> Design {
    let at = |i: usize| design.get(i).copied().unwrap_or(f64::NAN);
    Design::new(at(0), at(1), at(2), at(3))
}

fn planar_motion_svg(problem: &PlanarProblem, design_vector: &[f64], seed: u64) -> Result<String, RunError> {
    let unreachable = RunError::because("cannot draw the arm");
    let spread = destination_spread(problem, design_vector, seed).map_err(unreachable)?;
    let design = arm_design(design_vector);
    let motion = nominal_motion(problem, design).map_err(RunError::because("cannot draw the arm"))?;
    let task = &problem.task;
    let deterministic = problem.is_deterministic();
    // The seed picks the disturbance; without one it changes nothing.
    let seeded = if problem.disturbance.is_off() {
        String::new()
    } else {
        format!(", seed {seed}")
    };
    let title = format!(
        "arm l1 {:.3} m, l2 {:.3} m, m1 {:.2} kg, m2 {:.2} kg: {} motion in {} s, {}{seeded}",
        design.l1,
        design.l2,
        design.m1,
        design.m2,
        task.trajectory,
        task.duration,
        crate::commands::common::describe_scheme(&Problem::Planar(problem.clone()))
    );
    let corners = spread.corner_ends.len();
    let mut entries = vec![
        LegendEntry::new(
            "arm at t = 0, Tg/10, …, Tg (light → dark)",
            Mark::Line {
                colour: LINK,
                dashed: false,
            },
        ),
        LegendEntry::new(
            "end-effector path (nominal plan)",
            Mark::Line {
                colour: PATH,
                dashed: false,
            },
        ),
        LegendEntry::new("base: joint 1 at (0, 0)", Mark::Triangle { colour: BLACK }),
        LegendEntry::new(
            format!("start ({}, {}) m", task.start[0], task.start[1]),
            Mark::Ring { colour: START },
        ),
        LegendEntry::new(
            format!("destination ({}, {}) m", task.destination[0], task.destination[1]),
            Mark::Dot { colour: DESTINATION },
        ),
        LegendEntry::new("inset, mm from the destination:", Mark::Note),
        LegendEntry::new("desired point", Mark::Plus { colour: BLACK }),
    ];
    if deterministic {
        entries.push(LegendEntry::new(
            "end point (nominal arm, no disturbance)",
            Mark::Dot { colour: CORNER },
        ));
    } else {
        entries.push(LegendEntry::new(
            format!("end points of the {corners} corner runs (L8)"),
            Mark::Dot { colour: CORNER },
        ));
        entries.push(LegendEntry::new(
            "nominal arm, no disturbance: its end and its path in",
            Mark::Ring { colour: NOMINAL },
        ));
    }
    let error = if deterministic { "error" } else { "mean error" };
    entries.push(LegendEntry::new(
        format!("{error} (the cost): {:.4} mm", spread.mean_error_m * 1e3),
        Mark::DashedRing { colour: COST },
    ));

    render("the arm", ARM_SIZE, |root: &Area| -> Drawn {
        let body = root.titled(&title, font(TITLE_PX))?;
        let (left, right) = body.split_horizontally(ARM_PANEL);

        // The motion, framed to base, links and path.
        let points = motion
            .poses
            .iter()
            .flatten()
            .copied()
            .chain(motion.path.iter().copied());
        let points = points.chain([
            (task.start[0], task.start[1]),
            (task.destination[0], task.destination[1]),
        ]);
        let mut arm = position_chart(&left, bounding_box(points, 0.06, 0.05), ["x (m)", "y (m)"])?;
        arm.draw_series(LineSeries::new(motion.path.iter().copied(), PATH.stroke_width(2)))?;
        for (i, pose) in motion.poses.iter().enumerate() {
            let shade = LINK.mix(0.18 + 0.82 * i as f64 / (POSES - 1) as f64);
            arm.draw_series(LineSeries::new(pose.iter().copied(), shade.stroke_width(3)))?;
            arm.draw_series(std::iter::once(Circle::new(pose[1], 3, shade.filled())))?;
        }
        let arm_frame = frame_of(arm.plotting_area().get_pixel_range());
        let base = arm.backend_coord(&(0.0, 0.0));
        let start = arm.backend_coord(&(task.start[0], task.start[1]));
        let destination = arm.backend_coord(&(task.destination[0], task.destination[1]));
        draw_mark(root, Mark::Triangle { colour: BLACK }, base, 8)?;
        draw_mark(root, Mark::Ring { colour: START }, start, 8)?;
        draw_mark(root, Mark::Dot { colour: DESTINATION }, destination, 8)?;
        draw_frame(root, arm_frame)?;

        // The inset: millimetres around the desired point.
        let (_, legend_h) = legend_size(&entries);
        let (_, right_h) = right.dim_in_pixel();
        let (inset_area, legend_area) = right.split_vertically(right_h as i32 - legend_h - 2 * MARGIN);
        let inset_area = inset_area.titled("at the destination (mm)", font(AXIS_TITLE_PX))?;
        let r = spread.mean_error_m * 1e3;
        let ends: Vec<(f64, f64)> = spread.corner_ends.iter().map(|p| mm(*p, spread.desired)).collect();
        let nominal = mm(spread.nominal_end, spread.desired);
        let extent = ends
            .iter()
            .copied()
            .chain([(0.0, 0.0), (-r, -r), (r, r)])
            .chain((!deterministic).then_some(nominal));
        let mut inset = position_chart(&inset_area, bounding_box(extent, 0.1, 1e-3), ["Δx (mm)", "Δy (mm)"])?;
        let ring: Vec<(f64, f64)> = (0..=96)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 96.0;
                (r * a.cos(), r * a.sin())
            })
            .collect();
        inset.draw_series(DashedLineSeries::new(ring, 6, 4, COST.stroke_width(2)))?;
        let inset_frame = frame_of(inset.plotting_area().get_pixel_range());
        let tail = path_tail(
            spread.nominal_path.iter().map(|p| mm(*p, spread.desired)),
            inset.x_range(),
            inset.y_range(),
        );
        inset.draw_series(LineSeries::new(tail, NOMINAL.stroke_width(1)))?;
        if !deterministic {
            draw_mark(root, Mark::Ring { colour: NOMINAL }, inset.backend_coord(&nominal), 8)?;
        }
        let number = font(NOTE_PX).pos(Pos::new(HPos::Left, VPos::Bottom));
        for (i, end) in ends.iter().enumerate() {
            let (x, y) = inset.backend_coord(end);
            draw_mark(root, Mark::Dot { colour: CORNER }, (x, y), 8)?;
            if !deterministic {
                root.draw(&Text::new(format!("{}", i + 1), (x + 5, y - 4), number.clone()))?;
            }
        }
        // The desired point last, over any end point that lands on it.
        draw_mark(root, Mark::Plus { colour: BLACK }, inset.backend_coord(&(0.0, 0.0)), 8)?;
        draw_frame(root, inset_frame)?;

        // A leader from the destination to the inset.
        let target = (
            inset_frame[0].0,
            destination.1.clamp(inset_frame[0].1, inset_frame[1].1),
        );
        root.draw(&DashedPathElement::new(
            vec![(destination.0 + 8, destination.1), target],
            5,
            4,
            RGBColor(150, 150, 150).stroke_width(1),
        ))?;

        let (lx, ly) = legend_area.get_base_pixel();
        draw_legend(root, (lx + Y_LABEL_AREA / 3, ly + MARGIN), &entries)?;
        Ok(())
    })
}

/// The arm of `design` at eleven instants of its nominal motion, framed to
/// the motion (equal scales), start and destination marked; beside it an
/// inset at the destination in mm from the desired point, with the end
/// points of the cost's corner runs under `seed` (see
/// [`destination_spread`]) and a circle of their mean error.
pub fn arm_motion(path: &Path, problem: &Problem, design: &[f64], seed: u64) -> Result<(), RunError> {
    write_svg(path, &arm_motion_svg(problem, design, seed)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inset_points_are_the_corner_runs_the_cost_averages() {
        let problem = robopt_protocol::paper::planar_case("paper:cubic-i").unwrap();
        let design = Design::new(0.42, 0.37, 2.5, 1.5);
        for seed in [1, 7] {
            let spread = destination_spread(&problem, &design.to_array(), seed).unwrap();
            let evaluation =
                robopt_worker::CostModel::new(&Problem::Planar(problem.clone()), seed).evaluate(&design.to_array(), 0);
            assert_eq!(spread.corner_errors_m, evaluation.run_errors_m, "seed {seed}");
            assert_eq!(Some(spread.mean_error_m), evaluation.mean_error_m);
            for (end, error) in spread.corner_ends.iter().zip(&spread.corner_errors_m) {
                let d = ((end[0] - spread.desired[0]).powi(2) + (end[1] - spread.desired[1]).powi(2)).sqrt();
                assert!((d - error).abs() < 1e-15, "{d} vs {error}");
            }
        }
        let det = robopt_protocol::paper::planar_case("paper:det-cubic").unwrap();
        let spread = destination_spread(&det, &design.to_array(), 1).unwrap();
        assert_eq!(spread.corner_ends, vec![spread.nominal_end]);
        assert!(destination_spread(&problem, &[0.2, 0.2, 2.0, 2.0], 1).is_err());
    }

    #[test]
    fn equal_aspect_grows_the_narrow_side_only() {
        let [x, y] = equal_aspect([0.0..1.0, 0.0..1.0], (200.0, 100.0));
        assert_eq!((x.start, x.end), (-0.5, 1.5));
        assert_eq!((y.start, y.end), (0.0, 1.0));
        let [x, y] = bounding_box([(0.0, 0.0), (1.0, 0.5)], 0.1, 0.0);
        assert!((x.start + 0.1).abs() < 1e-12 && (x.end - 1.1).abs() < 1e-12);
        assert!((y.start + 0.1).abs() < 1e-12 && (y.end - 0.6).abs() < 1e-12);
    }
}
