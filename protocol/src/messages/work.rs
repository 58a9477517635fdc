//! Coordinator → one worker: designs to cost, with everything needed to cost
//! them (problem and seed), so a worker needs no other state.

use iceoryx2::prelude::*;

use crate::{Bounds, Disturbance, Problem, SimulationSettings, Task, Tolerance, Trajectory};

/// The problem in plain fields (SPEC §5 meaning, same units).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WireProblem.v1")]
#[repr(C)]
pub struct WireProblem {
    /// 0 cubic, 1 quintic.
    pub trajectory: u32,
    pub elbow_sign: i32,
    pub start: [f64; 2],
    pub destination: [f64; 2],
    pub duration: f64,
    /// l1, l2, m1, m2 [min, max].
    pub bounds: [[f64; 2]; 4],
    pub joint_limits: [[f64; 2]; 2],
    /// l1, l2, m1, m2 ±3σ half-widths.
    pub tolerance: [f64; 4],
    pub torque_sigma: [f64; 2],
    pub phi: f64,
    /// 1: common random numbers; 0: a realisation per evaluation.
    pub common_random_numbers: u32,
    pub _reserved: u32,
    pub dt: f64,
    pub friction: [f64; 2],
    pub gravity: f64,
}

impl From<&Problem> for WireProblem {
    fn from(p: &Problem) -> Self {
        WireProblem {
            trajectory: match p.task.trajectory {
                Trajectory::Cubic => 0,
                Trajectory::Quintic => 1,
            },
            elbow_sign: p.task.elbow_sign,
            start: p.task.start,
            destination: p.task.destination,
            duration: p.task.duration,
            bounds: [p.bounds.l1, p.bounds.l2, p.bounds.m1, p.bounds.m2],
            joint_limits: p.bounds.joint_limits,
            tolerance: p.tolerance.as_array(),
            torque_sigma: p.disturbance.torque_sigma,
            phi: p.disturbance.phi,
            common_random_numbers: u32::from(p.disturbance.common_random_numbers),
            _reserved: 0,
            dt: p.simulation.dt,
            friction: p.simulation.friction,
            gravity: p.simulation.gravity,
        }
    }
}

impl WireProblem {
    /// The problem, validated like one read from a file: a peer's message is
    /// never trusted.
    pub fn to_problem(&self) -> Result<Problem, crate::ProblemError> {
        let trajectory = match self.trajectory {
            0 => Trajectory::Cubic,
            1 => Trajectory::Quintic,
            other => {
                return Err(crate::ProblemError::invalid(
                    "task.trajectory",
                    other,
                    "unknown trajectory code",
                ))
            }
        };
        let [l1, l2, m1, m2] = self.bounds;
        let [tl1, tl2, tm1, tm2] = self.tolerance;
        let problem = Problem {
            task: Task {
                trajectory,
                start: self.start,
                destination: self.destination,
                duration: self.duration,
                elbow_sign: self.elbow_sign,
            },
            bounds: Bounds {
                l1,
                l2,
                m1,
                m2,
                joint_limits: self.joint_limits,
            },
            tolerance: Tolerance {
                l1: tl1,
                l2: tl2,
                m1: tm1,
                m2: tm2,
            },
            disturbance: Disturbance {
                torque_sigma: self.torque_sigma,
                phi: self.phi,
                common_random_numbers: self.common_random_numbers != 0,
            },
            simulation: SimulationSettings {
                dt: self.dt,
                friction: self.friction,
                gravity: self.gravity,
            },
        };
        problem.validate()?;
        Ok(problem)
    }
}

/// One design to cost, on the corners its mask names.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WorkItem.v1")]
#[repr(C)]
pub struct WorkItem {
    /// Unique within the run.
    pub item_id: u64,
    /// l1, l2, m1, m2 (m, m, kg, kg).
    pub design: [f64; 4],
    /// The disturbance realisation, when each evaluation draws its own.
    pub replicate: u32,
    /// Bit r set: simulate corner r.
    pub corner_mask: u32,
}

/// A batch of work for one worker.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.WorkMessage.v1")]
#[repr(C)]
pub struct WorkMessage {
    pub run_id: u64,
    /// Seed of the disturbance streams.
    pub seed: u64,
    pub problem: WireProblem,
    /// Valid entries of `items`.
    pub count: u32,
    pub _reserved: u32,
    pub items: [WorkItem; super::MAX_BATCH_ITEMS],
}

impl WorkItem {
    pub const EMPTY: WorkItem = WorkItem {
        item_id: 0,
        design: [0.0; 4],
        replicate: 0,
        corner_mask: 0,
    };
}

impl WorkMessage {
    /// `items` for `run_id` as messages of at most [`super::MAX_BATCH_ITEMS`].
    pub fn batches(
        run_id: u64,
        seed: u64,
        problem: WireProblem,
        items: &[WorkItem],
    ) -> impl Iterator<Item = WorkMessage> + '_ {
        items.chunks(super::MAX_BATCH_ITEMS).map(move |chunk| {
            let mut message = WorkMessage {
                run_id,
                seed,
                problem,
                count: chunk.len() as u32,
                _reserved: 0,
                items: [WorkItem::EMPTY; super::MAX_BATCH_ITEMS],
            };
            message.items[..chunk.len()].copy_from_slice(chunk);
            message
        })
    }

    /// The valid items, bounded by the array whatever `count` claims.
    pub fn items(&self) -> &[WorkItem] {
        &self.items[..(self.count as usize).min(super::MAX_BATCH_ITEMS)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_problem_survives_the_wire() {
        for name in crate::paper::case_names() {
            let p = crate::paper::case(&name).unwrap();
            assert_eq!(WireProblem::from(&p).to_problem().unwrap(), p, "{name}");
        }
    }

    #[test]
    fn a_corrupt_problem_from_a_peer_is_refused() {
        let mut wire = WireProblem::from(&Problem::default());
        wire.dt = f64::NAN;
        assert!(wire.to_problem().is_err());
        wire = WireProblem::from(&Problem::default());
        wire.trajectory = 9;
        assert!(wire.to_problem().is_err());
    }
}
