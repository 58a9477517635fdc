//! The command line (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::optimizer::OptimizerKind;

#[derive(Debug, Parser)]
#[command(
    name = "robopt",
    version,
    about = "Robust parameter design of robot manipulators: differential evolution over L8 tolerance corners"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write a commented problem file to start from (every key at its default).
    Init(crate::commands::InitArgs),
    /// Optimise a design (DE or GA) and write result.json, history.csv, history.svg.
    Run(RunArgs),
    /// Simulate one experiment: the commanded design driving the arm as built.
    Simulate(SimulateArgs),
    /// The robust cost of one design: its 8 L8 corners, their errors and the mean.
    Cost(CostArgs),
    /// Compare optimizers over seeds with Monte Carlo checks, tables and figures: on the source
    /// study's 13 cases (`study paper`) or on your problem (`study --problem FILE`).
    Study(StudyArgs),
    /// Monte Carlo check of one design: l, m ~ N(nominal, (tol/3)²) and a fresh disturbance per sample.
    Verify(VerifyArgs),
    /// Draw a finished run's figures again from its result.json: history.svg and arm.svg.
    Plot(crate::commands::PlotArgs),
    /// Make a certificate authority and certificates for TLS to remote workers (init, issue).
    Certs(crate::commands::CertsArgs),
    /// Write a problem file of a robot described elsewhere: `import urdf FILE --tip LINK`.
    Import(crate::commands::ImportArgs),
    /// Measure the kernel's throughput and the study's DE case end to end (medians).
    Bench(BenchArgs),
    /// Serve as a pool worker (what robopt-worker does; how robopt starts its workers).
    #[command(hide = true)]
    Worker(robopt_worker::serve::WorkerArgs),
}

#[derive(Debug, Clone, Args)]
pub struct ProblemArgs {
    /// A TOML problem file (docs/model.md §5; `[arm] kind = "dh"` for any serial arm, §7); every section optional.
    #[arg(long, value_name = "FILE", conflicts_with = "task")]
    pub problem: Option<PathBuf>,
    /// A built-in case: paper:cubic-i … paper:cubic-v, paper:quintic-i … paper:quintic-vi, paper:det-cubic, paper:det-quintic.
    #[arg(long, value_name = "NAME")]
    pub task: Option<String>,
    /// The robust cost's estimator, over the problem's [robust]: oa (the study's array), full-factorial, mc, lhs, sobol.
    #[arg(long, value_name = "NAME")]
    pub estimator: Option<String>,
    /// N, the points of a sampling estimator (mc, lhs; sobol: a power of two).
    #[arg(long, value_name = "N")]
    pub samples: Option<i64>,
    /// R, the disturbance realisations each run is simulated under.
    #[arg(long, value_name = "R")]
    pub replicates: Option<i64>,
    /// The objective over the simulations' errors: mean, mean+ks (with --k), max, quantile (with --q), sn.
    #[arg(long, value_name = "NAME")]
    pub objective: Option<String>,
    /// k of mean+ks: mean + k·standard deviation.
    #[arg(long, value_name = "K")]
    pub k: Option<f64>,
    /// q of quantile, in (0, 1).
    #[arg(long, value_name = "Q")]
    pub q: Option<f64>,
}

/// The design a command looks at: given, or the best of a finished run.
#[derive(Debug, Clone, Args)]
#[group(required = true, multiple = false)]
pub struct DesignArgs {
    /// The design: the problem's variables in order (planar arm: l1,l2,m1,m2 in m, m, kg, kg;
    /// a DH arm: its variables key-major, e.g. a2,a3,d1,m2,m3), or name=value pairs (a2=0.4,m2=2.5).
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    pub design: Option<String>,
    /// The best design of a finished run: its result.json or its folder; the run's problem
    /// and seed then apply unless --problem/--task or --seed are given.
    #[arg(long, value_name = "RUN")]
    pub design_from: Option<PathBuf>,
}

#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub design: DesignArgs,
    /// The arm as actually built (default: the design), given like --design; for a DH arm also name=value for any fixed parameter of any link (d4=0.10925).
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    pub actual: Option<String>,
    /// CSV of the torque disturbance, one row per step, one column per joint (τ1,τ2,… in N·m); replaces the problem's.
    #[arg(long, value_name = "CSV")]
    pub torque_noise_file: Option<PathBuf>,
    /// Seed of the disturbance stream (seed, corner 0, replicate 0); default 1, or the run's with --design-from.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write t, the joint angles, rates and torques, and the end point per step to this CSV.
    #[arg(long, value_name = "OUT")]
    pub trajectory_csv: Option<PathBuf>,
}

#[derive(Debug, Clone, Args)]
pub struct CostArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub design: DesignArgs,
    /// Seed of the disturbance streams; default 1, or the run's with --design-from.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Continue the killed run whose output folder is DIR from its last checkpoint.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["problem", "task", "optimizer", "settings", "population", "generations", "nof", "seed", "out", "force"])]
    pub resume: Option<PathBuf>,
    /// The optimizer (default de, or the problem file's [optimizer] name).
    #[arg(long, value_enum)]
    pub optimizer: Option<OptimizerKind>,
    /// A setting of the optimizer, KEY=VALUE (repeatable; over the problem file's
    /// [optimizer] keys); each optimizer's keys and defaults are listed under --optimizer.
    #[arg(long = "setting", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// Seed of the optimizer and of the disturbance streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (default runs/<task>-<optimizer>-s<seed>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Overwrite a finished result in the output folder.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub pool: PoolArgs,
}

/// The generations of a run whose population is given and budget is not.
pub const DEFAULT_GENERATIONS: usize = 50;

/// How large a run starts and how much it may spend. Flags win over the
/// problem file's `[optimizer]` section, which wins over the defaults.
#[derive(Debug, Clone, Default, Args)]
pub struct BudgetArgs {
    /// Initial population (NP of DE and GA; default the optimizer's own: 40 for de, ga
    /// and jde, 100 for shade, 18 per variable for lshade, 4 + 3 ln D for cmaes).
    #[arg(long)]
    pub population: Option<usize>,
    /// Generations after the initial population: a budget of NP x (generations + 1).
    #[arg(long, conflicts_with = "nof")]
    pub generations: Option<usize>,
    /// Budget in function evaluations (every candidate asked for, the initial population
    /// included); default 2040, the study's NP 40 x 51, or with --population NP x 51 (50
    /// generations). Equal NOF makes optimizers comparable.
    #[arg(long)]
    pub nof: Option<u64>,
}

impl BudgetArgs {
    /// The settings of a run of `optimizer` with `seed` on a box of
    /// `dimension` variables, from these flags over `file` (the problem
    /// file's `[optimizer]` section).
    pub fn settings(
        &self,
        optimizer: OptimizerKind,
        dimension: usize,
        seed: u64,
        file: &crate::input::OptimizerSection,
    ) -> Result<crate::run::RunSettings, crate::RunError> {
        let population = self
            .population
            .or(file.population)
            .unwrap_or_else(|| optimizer.default_population(dimension));
        let generations = self
            .generations
            .or(if self.nof.is_some() { None } else { file.generations });
        let settings = match (generations, self.nof.or(file.nof)) {
            (Some(0), _) => {
                return Err(crate::RunError::bad_input(
                    "--generations 0: a run needs at least one generation after the initial population",
                ))
            }
            (Some(generations), _) => crate::run::RunSettings::by_generations(optimizer, population, generations, seed),
            (None, Some(nof)) => crate::run::RunSettings {
                optimizer,
                population,
                budget_nof: nof,
                seed,
            },
            // No budget given: 50 generations of a population the user
            // chose (as before budgets were counted in NOF), else the
            // study's 2040 whatever the optimizer's own population.
            (None, None) if self.population.or(file.population).is_some() => {
                crate::run::RunSettings::by_generations(optimizer, population, DEFAULT_GENERATIONS, seed)
            }
            (None, None) => crate::run::RunSettings {
                optimizer,
                population,
                budget_nof: crate::run::DEFAULT_BUDGET_NOF,
                seed,
            },
        };
        Ok(settings)
    }
}

/// Who costs the designs: workers started for the command, workers started by
/// hand on a named pool, remote workers, or this process.
#[derive(Debug, Clone, Args)]
pub struct PoolArgs {
    /// Worker processes to start (default: one per available core); 0 costs in this process.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Name of the worker pool (default: a fresh one for this command).
    #[arg(long, value_name = "NAME")]
    pub pool: Option<String>,
    /// Start no workers: use those started separately with `robopt-worker --pool NAME`
    /// (--workers then says how many to wait for before starting; default 1).
    #[arg(long, requires = "pool")]
    pub no_spawn: bool,
    /// Seconds to wait for workers to join (and, with none left, to come back).
    #[arg(long, default_value_t = 60.0)]
    pub join_timeout_s: f64,
    /// Say on stderr also what is harmless (late duplicate results of hedged items).
    #[arg(long)]
    pub verbose: bool,
    #[command(flatten)]
    pub listen: ListenArgs,
}

/// Workers on other hosts, through zenoh.
#[derive(Debug, Clone, Default, Args)]
pub struct ListenArgs {
    /// Also accept workers on other hosts at this zenoh endpoint, e.g. tls/10.0.0.1:7447
    /// (with --tls) or tcp/10.0.0.1:7447 (they run `robopt-worker --connect ENDPOINT`).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// A file holding one line user:password: only workers presenting it are admitted.
    #[arg(long, value_name = "FILE", requires = "listen")]
    pub credentials: Option<PathBuf>,
    /// With a tls/ endpoint: a folder holding ca.pem, cert.pem and key.pem (`robopt certs
    /// issue`): the link is encrypted, and only workers with a certificate from that CA join.
    #[arg(long, value_name = "DIR", requires = "listen")]
    pub tls: Option<PathBuf>,
    /// Listen on a non-loopback address without --tls or --credentials (anyone who reaches it
    /// may join, and reads what crosses the link).
    #[arg(long, requires = "listen", conflicts_with_all = ["credentials", "tls"])]
    pub insecure: bool,
    /// Remote workers to wait for before starting (default 1 with --workers 0, else 0; more join at any time).
    #[arg(long, requires = "listen")]
    pub remote_workers: Option<usize>,
}

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Rounds of each measurement (the kernel runs three times as many).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Only the kernel, not the end-to-end runs.
    #[arg(long)]
    pub kernel_only: bool,
    /// Only the optimizers' benchmark: each optimizer's best value on the shifted sphere,
    /// ellipsoid, Rosenbrock and Rastrigin in 4 and 10 dimensions at 10 000 n evaluations,
    /// quartiles over seeds 1..=--seeds.
    #[arg(long, conflicts_with = "kernel_only")]
    pub optimizers: bool,
    /// Seeds of the optimizers' benchmark.
    #[arg(long, default_value_t = 11, requires = "optimizers")]
    pub seeds: u64,
    /// Only the simulation schemes' benchmark: corner-steps/s of open-loop Euler, PD Euler and PD RK4
    /// on the planar 2R (paper:cubic-i) and the UR5-like 6R, alternated round by round.
    #[arg(long, conflicts_with_all = ["kernel_only", "optimizers"])]
    pub schemes: bool,
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Args)]
pub struct StudyArgs {
    /// "paper": the source study's 13 cases with DE and GA. "optimizers": every optimizer on
    /// those cases (or on --problem) at each of --budgets, tested against DE. "estimators": every
    /// robust-cost estimator at each of --simulations, judged by Monte Carlo. Leave it out and
    /// give --problem or --task to run the paper's comparison on your own problem.
    pub name: Option<String>,
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Seeds per case and optimizer (default 5; 11 for the optimizers study).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// The optimizers to compare, comma-separated; the first is the one the others are tested
    /// against (default de,ga; every optimizer for the optimizers study).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub optimizers: Vec<OptimizerKind>,
    /// The optimizers study's budgets, NOF, comma-separated (default 2040,8160: the study's and
    /// four times it).
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["nof", "generations"])]
    pub budgets: Vec<u64>,
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// Monte Carlo samples per optimum (every seed's, robust cases).
    #[arg(long, default_value_t = 10_000)]
    pub mc: usize,
    /// The estimators study's budgets, simulations per candidate, comma-separated (default 8,16,64).
    #[arg(long, value_delimiter = ',')]
    pub simulations: Vec<usize>,
    /// The estimators study's designs per case for the rank correlation (default 200).
    #[arg(long)]
    pub designs: Option<usize>,
    /// Output folder (default runs/study-paper, or runs/study-<problem>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Overwrite a finished study in the output folder.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub pool: PoolArgs,
}

#[derive(Debug, Clone, Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub design: DesignArgs,
    /// Samples.
    #[arg(long, default_value_t = 10_000)]
    pub mc: usize,
    /// Seed of the sampling streams; default 1, or the run's with --design-from.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Who costs a command's designs, checked: the number of workers it
/// reports, and the pool to start (None: in this process).
#[derive(Debug, Clone)]
pub struct PoolPlan {
    pub workers: usize,
    pub options: Option<crate::pool::PoolOptions>,
}

impl PoolArgs {
    /// Workers this command starts on this machine (for memory estimates).
    pub fn spawned(&self) -> usize {
        match (self.no_spawn, self.workers) {
            (true, _) => 0,
            (false, Some(n)) => n,
            (false, None) => std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }

    /// The checked pool of a command; `pool_from_checkpoint` is the pool a
    /// resumed run used when it named one.
    pub fn resolve(&self, pool_from_checkpoint: Option<String>) -> Result<PoolPlan, crate::RunError> {
        use crate::RunError;
        // With --no-spawn, --workers is how many external workers to wait
        // for before the first generation (default 1; more may join).
        let workers = match (self.workers, self.no_spawn) {
            (Some(0), true) => {
                return Err(RunError::bad_input(
                    "--workers 0 with --no-spawn: an external pool needs at least one worker to wait for",
                ));
            }
            (Some(n), _) => n,
            (None, true) => 1,
            (None, false) => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        if workers > robopt_protocol::services::MAX_WORKERS {
            return Err(RunError::bad_input(format!(
                "--workers {workers}: a pool takes at most {}",
                robopt_protocol::services::MAX_WORKERS
            )));
        }
        let pool = self
            .pool
            .clone()
            .or(pool_from_checkpoint)
            .as_deref()
            .map(robopt_protocol::services::PoolName::parse)
            .transpose()?;
        if !(self.join_timeout_s.is_finite() && self.join_timeout_s > 0.0) {
            return Err(RunError::bad_input(format!(
                "--join-timeout-s {}: must be a positive number of seconds",
                self.join_timeout_s
            )));
        }
        let listen = self.listen.resolve(if self.no_spawn { 1 } else { workers })?;
        let use_pool = workers > 0 || self.no_spawn || listen.is_some();
        Ok(PoolPlan {
            workers,
            options: use_pool.then(|| crate::pool::PoolOptions {
                pool,
                workers,
                spawn: !self.no_spawn,
                join_timeout: std::time::Duration::from_secs_f64(self.join_timeout_s),
                listen,
                verbose: self.verbose,
            }),
        })
    }
}

impl ListenArgs {
    /// The checked remote side of the pool, if any: a valid endpoint,
    /// readable credentials, and no open door unless asked for.
    pub fn resolve(&self, local_workers: usize) -> Result<Option<crate::pool::Listen>, crate::RunError> {
        use robopt_protocol::remote::{Credentials, Endpoint, Scheme, TlsFiles};
        let Some(text) = &self.listen else {
            return Ok(None);
        };
        let endpoint = Endpoint::parse(text, "--listen").map_err(crate::RunError::bad_input)?;
        if endpoint.port() == 0 {
            return Err(crate::RunError::bad_input(format!(
                "--listen {endpoint}: port 0 would be a random port the workers cannot know; give one, e.g. {}",
                robopt_protocol::remote::DEFAULT_PORT
            )));
        }
        let credentials = self
            .credentials
            .as_deref()
            .map(|path| Credentials::load(path, "--credentials"))
            .transpose()
            .map_err(crate::RunError::bad_input)?;
        let tls = match (endpoint.scheme(), &self.tls) {
            (Scheme::Tls, Some(dir)) => Some(TlsFiles::load(dir, "--tls", true).map_err(crate::RunError::bad_input)?),
            (Scheme::Tls, None) => {
                return Err(crate::RunError::bad_input(format!(
                    "--listen {endpoint}: a tls/ endpoint needs --tls DIR (ca.pem, cert.pem, key.pem: robopt certs init DIR, then robopt certs issue DIR --name NAME --host HOST)"
                )))
            }
            (Scheme::Tcp, Some(dir)) => {
                return Err(crate::RunError::bad_input(format!(
                    "--tls {}: takes a tls/ endpoint, not --listen {endpoint}",
                    dir.display()
                )))
            }
            (Scheme::Tcp, None) => None,
        };
        if credentials.is_none() && tls.is_none() && !self.insecure && !endpoint.is_loopback() {
            return Err(crate::RunError::bad_input(format!(
                "--listen {endpoint}: a non-loopback address without --tls or --credentials admits anyone who can reach it; \
                 give --tls DIR (a tls/ endpoint: encrypted, and only workers with your CA's certificate join), \
                 --credentials FILE (one line user:password), or --insecure to accept that"
            )));
        }
        // Refused now rather than after the output folder is made: a port
        // in use, or an address not of this host. (Zenoh binds it again.)
        for address in endpoint
            .socket_addrs()
            .map_err(|e| crate::RunError::bad_input(format!("--listen {endpoint}: {e}")))?
        {
            std::net::TcpListener::bind(address)
                .map_err(|e| crate::RunError::bad_input(format!("--listen {endpoint}: cannot listen there: {e}")))?;
        }
        let wait_for = self.remote_workers.unwrap_or(usize::from(local_workers == 0));
        if wait_for == 0 && local_workers == 0 {
            return Err(crate::RunError::bad_input(
                "--remote-workers 0 with --workers 0: no worker would cost the run",
            ));
        }
        if wait_for > robopt_protocol::services::MAX_WORKERS {
            return Err(crate::RunError::bad_input(format!(
                "--remote-workers {wait_for}: a pool takes at most {}",
                robopt_protocol::services::MAX_WORKERS
            )));
        }
        Ok(Some(crate::pool::Listen {
            endpoint,
            credentials,
            tls,
            wait_for,
        }))
    }
}
