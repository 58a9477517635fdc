//! jDE: DE/rand/1/bin whose F and CR adapt themselves (Brest, Greiner,
//! Bošković, Mernik & Žumer 2006, "Self-adapting control parameters in
//! differential evolution", IEEE TEVC 10(6)).
//!
//! Every member carries its own F_i and CR_i (initially 0.5 and 0.9). Before
//! its trial is made, with probability τ1 the member draws a new
//! `F = F_l + U(0,1) F_u` (F_l 0.1, F_u 0.9: F in [0.1, 1.0)), and with
//! probability τ2 a new `CR = U(0,1)`; the trial uses them, and they stay
//! with the member only when its trial is selected (it is not worse under
//! Deb's rules). Mutation, crossover and the bound rule are DE's.

use rand::RngExt;
use serde::{Deserialize, Serialize};

use super::de::rand_1_bin;
use super::{Algorithm, Fitness, Generations, Member, Optimizer, Start};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JdeSettings {
    /// Probability τ1 of drawing a new F; default 0.1.
    pub tau_f: f64,
    /// Probability τ2 of drawing a new CR; default 0.1.
    pub tau_cr: f64,
    /// Lower end F_l of a new F; default 0.1.
    pub f_lower: f64,
    /// Width F_u of a new F; default 0.9.
    pub f_width: f64,
}

impl Default for JdeSettings {
    fn default() -> Self {
        JdeSettings {
            tau_f: 0.1,
            tau_cr: 0.1,
            f_lower: 0.1,
            f_width: 0.9,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Jde {
    settings: JdeSettings,
    g: Generations,
    /// Each member's F and CR (empty until the initial population is told).
    pub(crate) parameters: Vec<(f64, f64)>,
    /// The F and CR each asked trial was made with.
    trial_parameters: Vec<(f64, f64)>,
}

impl Algorithm for Jde {
    const NAME: &'static str = "jde";
    const ABOUT: &'static str = "self-adaptive DE, jDE (Brest et al. 2006): DE/rand/1/bin with each member's own F and CR; settings tau_f (0.1), tau_cr (0.1), f_lower (0.1), f_width (0.9)";
    const MINIMUM_POPULATION: usize = 4;
    type Settings = JdeSettings;

    fn check(settings: &JdeSettings) -> Result<(), String> {
        for (key, p) in [("tau_f", settings.tau_f), ("tau_cr", settings.tau_cr)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{key} = {p}: a probability lies in [0, 1]"));
            }
        }
        let (lower, width) = (settings.f_lower, settings.f_width);
        if !(lower.is_finite() && lower > 0.0 && width.is_finite() && width >= 0.0 && lower + width <= 2.0) {
            return Err(format!(
                "f_lower = {lower}, f_width = {width}: F is drawn from [f_lower, f_lower + f_width), which must lie in (0, 2]"
            ));
        }
        Ok(())
    }

    fn new(settings: JdeSettings, start: Start) -> Self {
        Jde {
            settings,
            g: Generations::new(start, Self::MINIMUM_POPULATION),
            parameters: Vec::new(),
            trial_parameters: Vec::new(),
        }
    }

    fn settings(&self) -> &JdeSettings {
        &self.settings
    }
}

impl Optimizer for Jde {
    fn ask(&mut self) -> Vec<super::Point> {
        if self.g.initialised() {
            let s = self.settings;
            let mut trials = Vec::with_capacity(self.parameters.len());
            self.trial_parameters.clear();
            for i in 0..self.parameters.len() {
                let (mut f, mut cr) = self.parameters[i];
                let (u1, u2, u3, u4): (f64, f64, f64, f64) = (
                    self.g.rng.random(),
                    self.g.rng.random(),
                    self.g.rng.random(),
                    self.g.rng.random(),
                );
                if u2 < s.tau_f {
                    f = s.f_lower + u1 * s.f_width;
                }
                if u4 < s.tau_cr {
                    cr = u3;
                }
                self.trial_parameters.push((f, cr));
                trials.push(rand_1_bin(&mut self.g, i, f, cr));
            }
            self.g.set_trials(trials);
        }
        self.g.asked()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let Some(told) = self.g.tell(fitness) else {
            self.parameters = vec![(0.5, 0.9); self.g.population.len()];
            return;
        };
        for ((member, trial), (parameters, tried)) in self
            .g
            .population
            .iter_mut()
            .zip(told)
            .zip(self.parameters.iter_mut().zip(&self.trial_parameters))
        {
            if trial.fitness.not_worse_than(&member.fitness) {
                *member = trial;
                *parameters = *tried;
            }
        }
    }

    fn population(&self) -> &[Member] {
        &self.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{optimizer_rng, Fitness, OptimizerKind, OptimizerSnapshot, Start};

    #[test]
    fn jde_reaches_the_stated_targets() {
        assert_meets_targets(OptimizerKind::Jde, [(4, 1e-8, 1e-8), (10, 1e-8, 1e-8)]);
    }

    /// The members' F and CR leave their initial 0.5 and 0.9 and spread over
    /// their ranges, and only through selected trials.
    #[test]
    fn each_members_f_and_cr_move() {
        let bounds = cube(4, -5.0, 5.0);
        let mut rng = optimizer_rng(3);
        let initial = (0..20).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds, initial, rng, budget_nof: 20 * 61 };
        let mut snapshot = OptimizerKind::Jde.build(&Default::default(), start).unwrap();
        for _ in 0..=60 {
            let optimizer = snapshot.as_optimizer();
            let points = optimizer.ask();
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(rastrigin(p))).collect();
            optimizer.tell(&fitness);
        }
        let OptimizerSnapshot::Jde(jde) = snapshot else { unreachable!() };
        let moved = jde.parameters.iter().filter(|&&(f, cr)| f != 0.5 && cr != 0.9).count();
        assert!(moved >= 10, "{:?}", jde.parameters);
        assert!(jde.parameters.iter().all(|&(f, _)| (0.1..1.0).contains(&f) || f == 0.5));
        assert!(jde.parameters.iter().all(|&(_, cr)| (0.0..1.0).contains(&cr) || cr == 0.9));
        let (lo, hi) = jde
            .parameters
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &(f, _)| (lo.min(f), hi.max(f)));
        assert!(hi - lo > 0.2, "F spread {lo}..{hi}");
    }
}
