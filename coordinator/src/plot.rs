//! SVG figures (plotters).

use std::path::Path;

use plotters::prelude::*;

use crate::run::GenerationRecord;
use crate::RunError;

/// One line of a history figure.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub dashed: bool,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor, dashed: bool) -> Self {
        Series {
            label: label.into(),
            points,
            colour,
            dashed,
        }
    }
}

pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Cost per generation on a log axis, one line per series.
pub fn cost_history(path: &Path, title: &str, series: &[Series]) -> Result<(), RunError> {
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let all: Vec<(f64, f64)> = series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|p| p.1 > 0.0 && p.1.is_finite())
            .collect();
        let x_max = all.iter().map(|p| p.0).fold(1.0, f64::max);
        let y_min = all.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let y_max = all.iter().map(|p| p.1).fold(0.0, f64::max);
        let (y_min, y_max) = if y_min.is_finite() && y_max > 0.0 {
            (y_min * 0.8, y_max * 1.25)
        } else {
            (1e-4, 1e-2)
        };
        let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(84)
            .build_cartesian_2d(0.0..x_max, (y_min..y_max).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("generation")
            .y_desc("mean positional error at the destination (m)")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .draw()?;
        for s in series {
            let style = ShapeStyle {
                color: s.colour.to_rgba(),
                filled: false,
                stroke_width: 2,
            };
            let points = s.points.iter().copied().filter(|p| p.1 > 0.0 && p.1.is_finite());
            let colour = s.colour;
            if s.dashed {
                chart.draw_series(DashedLineSeries::new(points, 6, 4, style))?
            } else {
                chart.draw_series(LineSeries::new(points, style))?
            }
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| RunError::failed(format!("cannot draw {}: {e}", path.display())))
}

/// The figure of one run: best and mean cost per generation.
pub fn run_history(path: &Path, title: &str, history: &[GenerationRecord]) -> Result<(), RunError> {
    let best = history.iter().map(|r| (r.generation as f64, r.best_cost_m)).collect();
    let mean = history.iter().map(|r| (r.generation as f64, r.mean_cost_m)).collect();
    cost_history(
        path,
        title,
        &[
            Series::new("best cost", best, PALETTE[0], false),
            Series::new("population mean", mean, PALETTE[1], true),
        ],
    )
}

/// The arm in `design` at eleven instants of its nominal motion along the
/// task (links as lines, base at the origin), with the end-effector path.
pub fn arm_motion(
    path: &Path,
    problem: &robopt_protocol::Problem,
    design: robopt_protocol::Design,
) -> Result<(), RunError> {
    use robopt_worker::kinematics::{forward_kinematics, inverse_kinematics};
    use robopt_worker::trajectory::JointTrajectory;
    let task = &problem.task;
    let ik = |p| inverse_kinematics(design.l1, design.l2, p, task.elbow_sign);
    let (Some(start), Some(end)) = (ik(task.start), ik(task.destination)) else {
        return Err(RunError::failed(format!(
            "cannot draw {}: the design does not reach the task",
            path.display()
        )));
    };
    let trajectory = JointTrajectory {
        start,
        end,
        duration_s: task.duration,
        law: task.trajectory,
    };
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let reach = design.l1 + design.l2;
        let root = SVGBackend::new(path, (700, 700)).into_drawing_area();
        root.fill(&WHITE)?;
        let title = format!(
            "optimal arm (l1 {:.3} m, l2 {:.3} m, m1 {:.2} kg, m2 {:.2} kg) along its {} task",
            design.l1, design.l2, design.m1, design.m2, task.trajectory
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(-reach..reach, -reach..reach)?;
        chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
        let path_points: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let [x, y] = forward_kinematics(
                    design.l1,
                    design.l2,
                    trajectory.sample(task.duration * i as f64 / 100.0).0,
                );
                (x, y)
            })
            .collect();
        chart
            .draw_series(LineSeries::new(path_points, PALETTE[3].stroke_width(2)))?
            .label("end-effector path");
        for i in 0..=10 {
            let q = trajectory.sample(task.duration * i as f64 / 10.0).0;
            let elbow = (design.l1 * q[0].cos(), design.l1 * q[0].sin());
            let [x, y] = forward_kinematics(design.l1, design.l2, q);
            let shade = PALETTE[0].mix(0.25 + 0.75 * i as f64 / 10.0);
            chart.draw_series(LineSeries::new(vec![(0.0, 0.0), elbow, (x, y)], shade.stroke_width(2)))?;
        }
        for (label, p) in [("start", task.start), ("destination", task.destination)] {
            chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 5, BLACK.filled())))?;
            chart.draw_series(std::iter::once(Text::new(
                label,
                (p[0] + 0.02, p[1] + 0.02),
                ("sans-serif", 14),
            )))?;
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| RunError::failed(format!("cannot draw {}: {e}", path.display())))
}
