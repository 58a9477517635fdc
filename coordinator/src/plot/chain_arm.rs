//! The figure of a DH chain's motion: the arm at eleven instants of its
//! nominal motion in two projections (top view x–y, side view x–z, equal
//! scales), and an inset at the desired point in mm with where the cost's
//! runs ended.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use robopt_protocol::dh::DhProblem;
use robopt_protocol::Problem;
use robopt_worker::chain::cost::{chain_task, nominal_chain, ChainCost};
use robopt_worker::chain::{forward_kinematics, simulate, Chain, Plan};
use robopt_worker::CostModel;

use super::arm::{
    bounding_box, position_chart, CORNER, COST, DESTINATION, LINK, MARGIN, NOMINAL, PATH, POSES, START, Y_LABEL_AREA,
};
use super::frame::{
    draw_frame, draw_legend, draw_mark, font, frame_of, legend_size, render, Area, Drawn, LegendEntry, Mark,
    AXIS_TITLE_PX, NOTE_PX, TITLE_PX,
};
use crate::RunError;

/// Size of the figure, px.
pub const CHAIN_SIZE: (u32, u32) = (1500, 720);
/// Width of each projection panel.
const PANEL: u32 = 520;
/// Samples of the tool path.
const PATH_SAMPLES: usize = 200;

/// The origins of frames 0 … n and the tool point at `q`, m: the arm as
/// its link bodies join them.
fn joint_points(chain: &Chain, q: &[f64]) -> Vec<[f64; 3]> {
    let mut points = vec![[0.0; 3]];
    for i in 1..=chain.joints() {
        let origin = Chain::new(&chain.links()[..i])
            .and_then(|c| forward_kinematics(&c, &q[..i]))
            .unwrap_or([f64::NAN; 3]);
        points.push(origin);
    }
    points.push(forward_kinematics(chain, q).unwrap_or([f64::NAN; 3]));
    points
}

/// Where the runs of the cost ended and their errors; the nominal arm's end
/// without disturbance.
struct Ends {
    runs: Vec<[f64; 3]>,
    /// ‖end − desired‖ of each run, m.
    errors_m: Vec<f64>,
    mean_error_m: Option<f64>,
    nominal: [f64; 3],
    /// The nominal arm's tool at every period of its run (no disturbance,
    /// the problem's controller), and at its end.
    nominal_path: Vec<[f64; 3]>,
}

fn ends(problem: &DhProblem, design: &[f64], seed: u64, plan: &Plan, nominal: &Chain) -> Result<Ends, RunError> {
    let mut cost = ChainCost::new(problem, seed);
    let chains = cost.run_chains(design).map_err(|e| RunError::failed(e.to_string()))?;
    let whole = Problem::Dh(problem.clone());
    let evaluation = CostModel::new(&whole, seed).evaluate(design, 0);
    // The runs' end points: each run with its own realisation, as costed;
    // the errors come from the cost model itself.
    let (mut runs, mut errors_m) = (Vec::new(), Vec::new());
    let steps_joints = plan.steps() * plan.joints();
    for (r, chain) in chains.iter().enumerate() {
        let noise = cost.realisation_of(r, 0);
        let noise = (noise.len() == steps_joints).then_some(noise);
        let outcome = simulate(plan, chain, noise.as_deref()).map_err(|e| RunError::failed(e.to_string()))?;
        runs.push(outcome.final_position);
        errors_m.push(outcome.final_error_m);
    }
    let mut nominal_path = Vec::with_capacity(plan.steps() + 1);
    let plain = robopt_worker::chain::simulate_observed(plan, nominal, None, |_, q, _, _| {
        nominal_path.push(forward_kinematics(nominal, q).unwrap_or([f64::NAN; 3]));
    })
    .map_err(|e| RunError::failed(e.to_string()))?;
    nominal_path.push(plain.final_position);
    Ok(Ends {
        runs,
        errors_m,
        mean_error_m: evaluation.mean_error_m,
        nominal: plain.final_position,
        nominal_path,
    })
}

/// The two coordinates of a projection.
fn project(p: [f64; 3], axes: [usize; 2]) -> (f64, f64) {
    (p[axes[0]], p[axes[1]])
}

pub fn chain_motion_svg(problem: &DhProblem, design: &[f64], seed: u64) -> Result<String, RunError> {
    let nominal = nominal_chain(problem, design);
    let scheme = robopt_worker::scheme::scheme_of(&Problem::Dh(problem.clone()), false);
    let plan = Plan::with_scheme(&nominal, &chain_task(problem), problem.dt, scheme)
        .map_err(|e| RunError::bad_input(format!("cannot draw the arm: {e}")))?;
    let mut ends = ends(problem, design, seed, &plan, &nominal)?;
    // Everything drawn is in the world ([arm] base places frame 0 in it).
    let world = |p: [f64; 3]| robopt_worker::chain::cost::point_in_world(problem, p);
    for p in ends.runs.iter_mut().chain(ends.nominal_path.iter_mut()) {
        *p = world(*p);
    }
    ends.nominal = world(ends.nominal);
    let base = world([0.0; 3]);
    let duration = problem.task.duration;
    let at = |s: f64| -> Vec<f64> { (0..plan.joints()).map(|j| plan.sample(duration * s, j)[0]).collect() };
    let poses: Vec<Vec<[f64; 3]>> = (0..POSES)
        .map(|i| {
            let points = joint_points(&nominal, &at(i as f64 / (POSES - 1) as f64));
            points.into_iter().map(world).collect()
        })
        .collect();
    let path: Vec<[f64; 3]> = (0..=PATH_SAMPLES)
        .map(|i| world(forward_kinematics(&nominal, &at(i as f64 / PATH_SAMPLES as f64)).unwrap_or([f64::NAN; 3])))
        .collect();
    let start = world(forward_kinematics(&nominal, &plan.start_q).unwrap_or([f64::NAN; 3]));
    let desired = world(plan.desired_point);
    let runs = ends.runs.len();
    let seeded = if problem.torque_sigma.iter().all(|&s| s == 0.0) {
        String::new()
    } else {
        format!(", seed {seed}")
    };
    let title = format!(
        "{}-joint arm: {} motion in {} s, {}{seeded}",
        plan.joints(),
        problem.task.trajectory,
        duration,
        crate::commands::common::describe_scheme(&Problem::Dh(problem.clone()))
    );
    // The inset shows the two axes along which the ends spread most.
    let spread = |axis: usize| {
        let values = ends.runs.iter().map(|p| p[axis] - desired[axis]);
        let (lo, hi) = values.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        hi - lo
    };
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| spread(b).total_cmp(&spread(a)));
    let mut inset_axes = [order[0], order[1]];
    inset_axes.sort();
    let axis_name = ["x", "y", "z"];

    let mut entries = vec![
        LegendEntry::new(
            "arm at t = 0, Tg/10, …, Tg (light → dark)",
            Mark::Line {
                colour: LINK,
                dashed: false,
            },
        ),
        LegendEntry::new(
            "tool path (nominal plan)",
            Mark::Line {
                colour: PATH,
                dashed: false,
            },
        ),
        LegendEntry::new("base: frame 0", Mark::Triangle { colour: BLACK }),
        LegendEntry::new(
            format!("start ({:.3}, {:.3}, {:.3}) m", start[0], start[1], start[2]),
            Mark::Ring { colour: START },
        ),
        LegendEntry::new(
            format!(
                "desired point ({:.3}, {:.3}, {:.3}) m",
                desired[0], desired[1], desired[2]
            ),
            Mark::Dot { colour: DESTINATION },
        ),
        LegendEntry::new(
            format!(
                "inset, mm from the desired point ({}–{}):",
                axis_name[inset_axes[0]], axis_name[inset_axes[1]]
            ),
            Mark::Note,
        ),
        LegendEntry::new("desired point", Mark::Plus { colour: BLACK }),
        LegendEntry::new(
            if runs == 1 {
                "end point of the one run".to_string()
            } else {
                let (lo, hi) = ends
                    .errors_m
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| (lo.min(e), hi.max(e)));
                format!("ends of the {runs} runs (errors {:.2}–{:.2} mm)", lo * 1e3, hi * 1e3)
            },
            Mark::Dot { colour: CORNER },
        ),
        LegendEntry::new(
            "nominal arm, no disturbance: its end and its path in",
            Mark::Ring { colour: NOMINAL },
        ),
    ];
    match ends.mean_error_m {
        Some(mean) => entries.push(LegendEntry::new(
            format!("mean 3-D error (the cost): {:.4} mm", mean * 1e3),
            Mark::DashedRing { colour: COST },
        )),
        None => entries.push(LegendEntry::new("a run diverged: no cost", Mark::Note)),
    }

    render("the arm", CHAIN_SIZE, |root: &Area| -> Drawn {
        let body = root.titled(&title, font(TITLE_PX))?;
        let (views, right) = body.split_horizontally(2 * PANEL);
        let (top, side) = views.split_horizontally(PANEL);
        for (area, axes, titles, name) in [
            (&top, [0, 1], ["x (m)", "y (m)"], "top view"),
            (&side, [0, 2], ["x (m)", "z (m)"], "side view"),
        ] {
            let area = area.titled(name, font(AXIS_TITLE_PX))?;
            let points = poses
                .iter()
                .flatten()
                .chain(&path)
                .chain([&start, &desired])
                .map(|p| project(*p, axes));
            let mut chart = position_chart(&area, bounding_box(points, 0.06, 0.05), titles)?;
            chart.draw_series(LineSeries::new(
                path.iter().map(|p| project(*p, axes)),
                PATH.stroke_width(2),
            ))?;
            for (i, pose) in poses.iter().enumerate() {
                let shade = LINK.mix(0.18 + 0.82 * i as f64 / (POSES - 1) as f64);
                chart.draw_series(LineSeries::new(
                    pose.iter().map(|p| project(*p, axes)),
                    shade.stroke_width(3),
                ))?;
                chart.draw_series(
                    pose[1..pose.len() - 1]
                        .iter()
                        .map(|p| Circle::new(project(*p, axes), 3, shade.filled())),
                )?;
            }
            let frame = frame_of(chart.plotting_area().get_pixel_range());
            draw_mark(
                root,
                Mark::Triangle { colour: BLACK },
                chart.backend_coord(&project(base, axes)),
                8,
            )?;
            draw_mark(
                root,
                Mark::Ring { colour: START },
                chart.backend_coord(&project(start, axes)),
                8,
            )?;
            draw_mark(
                root,
                Mark::Dot { colour: DESTINATION },
                chart.backend_coord(&project(desired, axes)),
                8,
            )?;
            draw_frame(root, frame)?;
        }

        let (_, legend_h) = legend_size(&entries);
        let (_, right_h) = right.dim_in_pixel();
        let (inset_area, legend_area) = right.split_vertically(right_h as i32 - legend_h - 2 * MARGIN);
        let inset_area = inset_area.titled("at the desired point (mm)", font(AXIS_TITLE_PX))?;
        let mm = |p: [f64; 3]| {
            (
                (p[inset_axes[0]] - desired[inset_axes[0]]) * 1e3,
                (p[inset_axes[1]] - desired[inset_axes[1]]) * 1e3,
            )
        };
        let r = ends.mean_error_m.unwrap_or(0.0) * 1e3;
        let points: Vec<(f64, f64)> = ends.runs.iter().map(|p| mm(*p)).collect();
        let nominal_end = mm(ends.nominal);
        let extent = points
            .iter()
            .copied()
            .chain([(0.0, 0.0), (-r, -r), (r, r), nominal_end]);
        let titles = [
            format!("Δ{} (mm)", axis_name[inset_axes[0]]),
            format!("Δ{} (mm)", axis_name[inset_axes[1]]),
        ];
        let mut inset = position_chart(
            &inset_area,
            bounding_box(extent, 0.1, 1e-3),
            [titles[0].as_str(), titles[1].as_str()],
        )?;
        if r > 0.0 {
            let ring: Vec<(f64, f64)> = (0..=96)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 96.0;
                    (r * a.cos(), r * a.sin())
                })
                .collect();
            inset.draw_series(DashedLineSeries::new(ring, 6, 4, COST.stroke_width(2)))?;
        }
        let frame = frame_of(inset.plotting_area().get_pixel_range());
        let tail = super::arm::path_tail(
            ends.nominal_path.iter().map(|p| mm(*p)),
            inset.x_range(),
            inset.y_range(),
        );
        inset.draw_series(LineSeries::new(tail, NOMINAL.stroke_width(1)))?;
        draw_mark(
            root,
            Mark::Ring { colour: NOMINAL },
            inset.backend_coord(&nominal_end),
            8,
        )?;
        let number = font(NOTE_PX).pos(Pos::new(HPos::Left, VPos::Bottom));
        for (i, end) in points.iter().enumerate() {
            let (x, y) = inset.backend_coord(end);
            draw_mark(root, Mark::Dot { colour: CORNER }, (x, y), 6)?;
            if runs <= 16 {
                root.draw(&Text::new(format!("{}", i + 1), (x + 5, y - 4), number.clone()))?;
            }
        }
        draw_mark(root, Mark::Plus { colour: BLACK }, inset.backend_coord(&(0.0, 0.0)), 8)?;
        draw_frame(root, frame)?;

        let (lx, ly) = legend_area.get_base_pixel();
        draw_legend(root, (lx + Y_LABEL_AREA / 3, ly + MARGIN), &entries)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inset_points_are_the_runs_the_cost_averages() {
        let toml = r#"
            [arm]
            kind = "dh"
            gravity = [0.0, -9.81, 0.0]
            [[arm.link]]
            a = { bounds = [0.3, 0.5], tolerance = 1e-4 }
            m = { value = 2.0, tolerance = 1e-3 }
            friction = 2.0
            [[arm.link]]
            a = 0.35
            m = { bounds = [1.0, 3.0], tolerance = 1e-3 }
            friction = 1.0
            [task]
            start_q = [0.1, 0.8]
            destination_q = [0.9, 0.5]
            duration = 0.3
        "#;
        let Ok(Problem::Dh(problem)) = Problem::from_toml(toml) else {
            panic!("the test problem reads");
        };
        let design = [0.4, 1.5];
        let nominal = nominal_chain(&problem, &design);
        let plan = Plan::new(&nominal, &chain_task(&problem), problem.dt).unwrap();
        let ends = ends(&problem, &design, 3, &plan, &nominal).unwrap();
        assert_eq!(ends.nominal_path.len(), plan.steps() + 1);
        assert_eq!(ends.nominal_path.last(), Some(&ends.nominal));
        let evaluation = CostModel::new(&Problem::Dh(problem.clone()), 3).evaluate(&design, 0);
        assert_eq!(ends.runs.len(), 8, "three factors (a1, m1, m2): L8");
        assert_eq!(ends.errors_m, evaluation.run_errors_m);
        assert_eq!(ends.mean_error_m, evaluation.mean_error_m);
        let svg = chain_motion_svg(&problem, &design, 3).unwrap();
        assert!(svg.contains("top view") && svg.contains("side view") && svg.contains("8 runs"));
    }
}
