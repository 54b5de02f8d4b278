//! The `vbi` command line: raw arguments → validated configuration → library calls.

/// `println!` to stdout that ends the program quietly (status 0) when the
/// reader has closed the pipe (`vbi modes … | head`), as ripgrep does, and
/// with a message on any other write error.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            $crate::cli::stdout_failed(&e);
        }
    }};
}

/// The end of the program after a failed write to stdout.
pub fn stdout_failed(e: &std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("error: writing to stdout: {e}");
    std::process::exit(1);
}

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use crate::output::{self, Summary};
use crate::run::{self, RunPlan};
use crate::scenario::{Scenario, ScenarioError};
use crate::transport::{ShmOptions, TransportKind};

/// vbi — open vehicle–bridge interaction co-simulator.
#[derive(Debug, Parser)]
#[command(name = "vbi", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a coupled crossing and write summary.json and history.csv.
    Run(RunArgs),
    /// Print the bridge's natural frequencies.
    Modes(ModesArgs),
    /// Validate a scenario and print what it describes (nothing is simulated).
    Check(ScenarioArgs),
    /// Measure the shm transport: exchange latency and a crossing's wall time vs inproc.
    Bench(BenchArgs),
    /// Road profiles: generate (ISO 8608) and classify (Welch PSD fit).
    #[command(subcommand)]
    Road(RoadCommand),
    /// Parameter sweeps / Monte Carlo studies (resumable, parallel, shardable).
    Sweep(SweepArgs),
    /// Design-code impact factors for a bridge frequency and span.
    Code(CodeArgs),
    /// Vehicle information: DOFs, masses, static loads, modes.
    #[command(subcommand)]
    Vehicle(VehicleCommand),
    /// FMI 3.0: export a vehicle as a Co-Simulation FMU, inspect or run an FMU.
    #[command(subcommand)]
    Fmu(FmuCommand),
    /// Measured field records: import and check (see docs/field-tests.md).
    #[command(subcommand)]
    Measured(crate::field::cli::MeasuredCommand),
    /// Run the crossing a measured record shows and compare them sensor by sensor.
    Compare(crate::field::cli::CompareArgs),
    /// Write a self-contained report.html of a run or a sweep directory.
    Report(ReportArgs),
}

/// `vbi report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A run directory (summary.json, history.csv) or a sweep directory (results.csv).
    pub dir: PathBuf,
    /// The HTML file to write (default: DIR/report.html).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi fmu …`.
#[derive(Debug, Subcommand)]
pub enum FmuCommand {
    /// Export the scenario's vehicle as an FMI 3.0 Co-Simulation FMU.
    Export(FmuExportArgs),
    /// Describe an FMU: model, state support, contacts, parameters.
    Info(FmuInfoArgs),
    /// Run an FMU standalone on a CSV of inputs (FMPy's call sequence) and
    /// write its outputs as CSV.
    Simulate(FmuSimulateArgs),
}

/// `vbi fmu export`.
#[derive(Debug, Args)]
pub struct FmuExportArgs {
    /// Scenario whose `[vehicle]` (and `[contact]`) is exported.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The `.fmu` file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Declare and implement no FMU-state support (for testing importers).
    #[arg(long)]
    pub without_state: bool,
}

/// `vbi fmu info`.
#[derive(Debug, Args)]
pub struct FmuInfoArgs {
    /// The `.fmu` file (any FMI 3.0 Co-Simulation FMU).
    pub fmu: PathBuf,
    /// Check the mapping of this scenario's `[vehicle] model = "fmu"` table
    /// (contacts, monitors, parameters, input timing) against the FMU.
    #[arg(long, value_name = "SCENARIO.toml")]
    pub scenario: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi fmu simulate`.
#[derive(Debug, Args)]
pub struct FmuSimulateArgs {
    /// The `.fmu` file.
    pub fmu: PathBuf,
    /// CSV with a `time` column and one column per FMU input (header = variable names).
    #[arg(long)]
    pub inputs: PathBuf,
    /// Output variables to record (default: the contact forces of the
    /// mapping — the scenario's, or the naming convention's).
    #[arg(long = "output", value_name = "NAME")]
    pub outputs: Vec<String>,
    /// Set a parameter, `NAME=VALUE` (repeatable; after the scenario's).
    #[arg(long = "parameter", value_name = "NAME=VALUE")]
    pub parameters: Vec<String>,
    /// Take the mapping and parameters of this scenario's `[vehicle] model = "fmu"` table.
    #[arg(long, value_name = "SCENARIO.toml")]
    pub scenario: Option<PathBuf>,
    /// The CSV to write (`time` then the outputs, at every input row time).
    #[arg(long)]
    pub out: PathBuf,
}

/// `vbi vehicle …`.
#[derive(Debug, Subcommand)]
pub enum VehicleCommand {
    /// DOF list, total mass, static axle loads and natural frequencies with mode descriptions.
    Info(ScenarioArgs),
}

/// `vbi sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// `merge DIR... --out DIR` joins shard results.
    #[command(subcommand)]
    pub merge: Option<SweepCommand>,
    /// Sweep file (TOML; see scenarios/README.md).
    pub sweep: Option<PathBuf>,
    /// Output directory (results.csv, stats.json, stats.csv, report.md, plots).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Parallel runs (default: number of CPUs).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Over shm: runs per batch, 1–64 (each worker's process pair serves a
    /// batch's runs at once, one model per run, waking once per exchange for
    /// all of them); 1: one run at a time per pair. Results do not depend on it.
    #[arg(long, default_value_t = crate::sweep::DEFAULT_BATCH as u64,
          value_parser = clap::value_parser!(u64).range(1..=interfaces::shm::MAX_BATCH as u64))]
    pub batch: u64,
    /// Over shm: memory the workers' batches may fill with step records
    /// together, MB (each run's records ≈ 1 kB per time step, kept until it
    /// ends); `--batch` is lowered to fit. Default: half of the memory this
    /// process may still take (available memory, or its memory cgroup's
    /// limit, e.g. a Slurm job's `--mem`).
    #[arg(long, value_name = "MB", value_parser = clap::value_parser!(u64).range(1..))]
    pub batch_memory_mb: Option<u64>,
    /// Run only share I of N (1-based), e.g. `--shard 2/3`, for job arrays.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Stop after this many new runs (the sweep can be resumed later).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Transport of every run (default: the sweep file's `transport`, `shm`).
    #[arg(long, value_enum)]
    pub transport: Option<TransportKind>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write a Slurm job array (DIR/slurm/array.sbatch: task I runs shard I
    /// of --tasks into DIR/shards/I, with --jobs as --cpus-per-task) and a
    /// merge job (DIR/slurm/merge.sbatch) instead of running.
    #[arg(long)]
    pub slurm: bool,
    /// With --slurm: also submit them (sbatch, or $VBI_SBATCH), the merge
    /// after the whole array (afterok).
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// With --slurm: array tasks (shards).
    #[arg(long, default_value_t = 4)]
    pub tasks: usize,
    /// With --slurm: an extra #SBATCH option, e.g. `--sbatch=--partition=short`
    /// or `--sbatch=--time=01:00:00` (repeatable).
    #[arg(
        long = "sbatch",
        value_name = "OPTION",
        allow_hyphen_values = true,
        requires = "slurm"
    )]
    pub sbatch: Vec<String>,
    /// With --slurm: a shell line run before vbi in every job, e.g.
    /// `--slurm-setup "module load gcc"` (repeatable).
    #[arg(long = "slurm-setup", value_name = "LINE", requires = "slurm")]
    pub slurm_setup: Vec<String>,
}

/// `vbi sweep merge`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Merge the results of several sweep directories (shards) and analyse them.
    Merge {
        /// Sweep directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `vbi code`.
#[derive(Debug, Args)]
pub struct CodeArgs {
    /// First bending frequency, Hz.
    #[arg(long)]
    pub frequency: f64,
    /// Span (loaded length), m.
    #[arg(long)]
    pub span: f64,
    /// Axles of the design vehicle (CSA S6).
    #[arg(long, default_value_t = 3)]
    pub axles: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi road …`.
#[derive(Debug, Subcommand)]
pub enum RoadCommand {
    /// Generate a random profile (harmonic superposition) and write it as CSV.
    Generate(RoadGenerateArgs),
    /// Estimate Gd(n₀), the ISO 8608 class and the RMS of a profile CSV.
    Classify(RoadClassifyArgs),
}

/// `vbi road generate`.
#[derive(Debug, Args)]
pub struct RoadGenerateArgs {
    /// ISO 8608 class A…H, or very-good | good | average | poor (n₀ = 1/2π).
    #[arg(long)]
    pub class: Option<String>,
    /// Explicit Gd(n₀), m³.
    #[arg(long)]
    pub gd_n0: Option<f64>,
    /// Profile length, m.
    #[arg(long, default_value_t = 200.0)]
    pub length: f64,
    /// Sample spacing, m.
    #[arg(long, default_value_t = 0.05)]
    pub dx: f64,
    /// Seed of the random phases.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of harmonics.
    #[arg(long, default_value_t = 2000)]
    pub harmonics: usize,
    /// Wheel tracks to write (1 or 2).
    #[arg(long, default_value_t = 1)]
    pub tracks: usize,
    /// Relation of the two tracks: identical | independent | exponential.
    #[arg(long, default_value = "exponential")]
    pub coherence: String,
    /// Distance between the tracks, m (exponential coherence).
    #[arg(long, default_value_t = 1.8)]
    pub track_distance: f64,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi road classify`.
#[derive(Debug, Args)]
pub struct RoadClassifyArgs {
    /// Profile CSV `x_m,left_m[,right_m]`.
    pub file: PathBuf,
    /// Track to classify: left | right.
    #[arg(long, default_value = "left")]
    pub track: String,
    /// Welch segment length, m.
    #[arg(long, default_value_t = 100.0)]
    pub segment_length: f64,
    /// Fit band [n₁, n₂], cycle/m.
    #[arg(long, num_args = 2, default_values_t = [0.011, 2.83])]
    pub band: Vec<f64>,
    /// Write an SVG plot of the PSD against the class lines.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `vbi bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scenario and overrides.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Simulated time of the timed crossing, s (reached by setting run.free_vibration).
    #[arg(long, default_value_t = 10.0)]
    pub simulated_time: f64,
    /// Round trips timed for the latency figures.
    #[arg(long, default_value_t = 20_000)]
    pub exchanges: usize,
    /// Timed crossings per transport (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Skip the run with one CPU-bound neighbour per core.
    #[arg(long)]
    pub no_loaded: bool,
    /// Crossings in the batch timed over one process pair, as `vbi sweep`
    /// runs them (1–64; 0 skips it).
    #[arg(long, default_value_t = 16,
          value_parser = clap::value_parser!(u32).range(0..=interfaces::shm::MAX_BATCH as i64))]
    pub batch: u32,
}

/// A scenario with overrides.
#[derive(Debug, Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Override a scenario key, e.g. `--set run.speed=20` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Print exactly one JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `vbi modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Scenario and overrides.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Write the modal model (frequencies, damping, mass-normalised deck
    /// shapes) to this `.json` or `.csv` file — the layout `model =
    /// "imported-modes"` reads.
    #[arg(long, value_name = "FILE")]
    pub export: Option<PathBuf>,
    /// Plot the first `--count` mode shapes (vertical component along every
    /// girder line) to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Modes to plot.
    #[arg(long, default_value_t = 6)]
    pub count: usize,
}

/// `vbi run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario and overrides.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory (default: out/<scenario name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How the orchestrator reaches the vehicle and bridge slaves: `shm`
    /// (separate processes over iceoryx2 shared memory) or `inproc`.
    #[arg(long, value_enum, default_value_t = TransportKind::Shm)]
    pub transport: TransportKind,
    /// shm: the vehicle process [env: VBI_VEHICLE_PROC; default: next to vbi].
    #[arg(long, value_name = "PATH")]
    pub vehicle_proc: Option<PathBuf>,
    /// shm: the bridge process [env: VBI_BRIDGE_PROC; default: next to vbi].
    #[arg(long, value_name = "PATH")]
    pub bridge_proc: Option<PathBuf>,
    /// Solve the vehicle and the bridge as one coupled system (the reference
    /// the partitioned schemes converge to); in-process, no coupling iteration.
    #[arg(long)]
    pub monolithic: bool,
    /// Also write iterations.csv (one row per step) and convergence.csv (one row per iteration).
    #[arg(long)]
    pub diagnostics: bool,
    /// shm: longest wait for one reply of a slave process, s.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    pub reply_timeout: f64,
}

impl RunArgs {
    /// The transport options.
    #[must_use]
    pub fn shm_options(&self) -> ShmOptions {
        ShmOptions {
            vehicle_proc: self.vehicle_proc.clone(),
            bridge_proc: self.bridge_proc.clone(),
            reply_timeout: std::time::Duration::from_secs_f64(
                self.reply_timeout.clamp(0.001, 3600.0),
            ),
            ..ShmOptions::default()
        }
    }
}

/// A failed command.
#[derive(thiserror::Error, Debug)]
pub enum CliError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run failed; partial results were written to `out`.
    #[error("{error}\n(partial results written to {})", out.display())]
    Run {
        /// Where partial results are.
        out: PathBuf,
        /// Why (printed once: not the error's `source`, which would repeat it).
        error: run::RunError,
    },
    /// The run could not start.
    #[error(transparent)]
    Setup(#[from] run::RunError),
    /// Bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// A sweep failed.
    #[error(transparent)]
    Sweep(#[from] crate::sweep::SweepError),
    /// Writing results failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Executes a parsed command line; what it prints goes to stdout.
pub fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run(a) => cmd_run(&a),
        Command::Modes(a) => cmd_modes(&a),
        Command::Check(a) => cmd_check(&a),
        Command::Bench(a) => cmd_bench(&a),
        Command::Road(RoadCommand::Generate(a)) => cmd_road_generate(&a),
        Command::Road(RoadCommand::Classify(a)) => cmd_road_classify(&a),
        Command::Sweep(a) => cmd_sweep(&a),
        Command::Code(a) => cmd_code(&a),
        Command::Vehicle(VehicleCommand::Info(a)) => cmd_vehicle_info(&a),
        Command::Fmu(FmuCommand::Export(a)) => cmd_fmu_export(&a),
        Command::Fmu(FmuCommand::Info(a)) => cmd_fmu_info(&a),
        Command::Fmu(FmuCommand::Simulate(a)) => cmd_fmu_simulate(&a),
        Command::Measured(crate::field::cli::MeasuredCommand::Import(a)) => {
            crate::field::cli::execute_import(&a)
                .map(drop)
                .map_err(|e| CliError::Usage(e.to_string()))
        }
        Command::Compare(a) => crate::field::cli::execute_compare(&a)
            .map(drop)
            .map_err(|e| CliError::Usage(e.to_string())),
        Command::Report(a) => cmd_report(&a),
    }
}

fn cmd_report(a: &ReportArgs) -> Result<(), CliError> {
    let w = crate::report::write_report(&a.dir, a.out.as_deref())
        .map_err(|e| CliError::Usage(e.to_string()))?;
    if a.json {
        out!(
            "{}",
            serde_json::json!({
                "report": w.path,
                "kind": match w.kind { crate::report::Kind::Run => "run", crate::report::Kind::Sweep => "sweep" },
                "figures": w.figures,
            })
        );
    } else {
        out!("wrote {} ({} figures)", w.path.display(), w.figures.len());
    }
    Ok(())
}

fn load(a: &ScenarioArgs) -> Result<Scenario, CliError> {
    Ok(Scenario::load(&a.scenario, &a.overrides)?)
}

fn cmd_modes(a: &ModesArgs) -> Result<(), CliError> {
    let s = load(&a.scenario)?;
    let plan = RunPlan::new(&s);
    let solving = crate::progress::Spinner::start("bridge eigen-solve", !a.scenario.json);
    let modes = crate::partitions::bridge_modes(&plan.bridge);
    drop(solving);
    let (info, modal) = modes.map_err(|failure| {
        run::RunError::Transport(crate::transport::TransportError::Build {
            role: "bridge",
            failure,
        })
    })?;
    let need_modal = |what: &str| {
        modal.as_ref().ok_or_else(|| {
            CliError::Usage(format!(
                "{what} needs the modal solver (bridge.solver = \"modal\")"
            ))
        })
    };
    if let Some(path) = &a.export {
        need_modal("--export")?
            .write(path)
            .map_err(|source| CliError::Io {
                path: path.clone(),
                source,
            })?;
    }
    if let Some(path) = &a.plot {
        let svg =
            crate::plot::mode_shapes(&need_modal("--plot")?.shapes(), &info.mode_types, a.count);
        crate::plot::write_figure(path, &svg).map_err(|source| CliError::Io {
            path: path.clone(),
            source,
        })?;
    }
    let f = &info.frequencies_hz;
    if a.scenario.json {
        let j = serde_json::json!({
            "model": info.model,
            "frequencies_hz": f,
            "mode_types": info.mode_types,
            "bridge_length_m": info.length_m,
            "supports_m": info.supports_m,
            "girder_offsets_m": info.line_offsets_m,
            "radius_m": info.radius_m,
            "dofs": info.dofs,
        });
        out!("{j}");
    } else {
        out!(
            "{}: {}, {} DOFs, {} modes",
            a.scenario.scenario.display(),
            info.model,
            info.dofs,
            f.len()
        );
        for (i, fi) in f.iter().enumerate() {
            out!(
                "  mode {:>3}: {:>10.4} Hz  {}",
                i + 1,
                fi,
                info.mode_types.get(i).map_or("", String::as_str)
            );
        }
        if let Some(p) = &a.export {
            out!("modal model written to {}", p.display());
        }
        if let Some(p) = &a.plot {
            out!("mode shapes plotted in {}", p.display());
        }
    }
    Ok(())
}

fn cmd_check(a: &ScenarioArgs) -> Result<(), CliError> {
    let s = load(a)?;
    let plan = RunPlan::new(&s);
    let (v, b) = run::describe_instantiated(&s)?;
    let (v, b) = (&v, &crate::output::BridgeSummary::from(&b));
    if a.json {
        let j = serde_json::json!({
            "valid": true,
            "steps": plan.steps,
            "duration_s": s.duration_s(),
            "bridge": b,
            "vehicle": v,
        });
        out!("{j}");
    } else {
        out!("{}: valid", a.scenario.display());
        out!(
            "  bridge : {} m, {} DOFs, f1 = {:.3} Hz",
            b.length_m,
            b.dofs,
            b.frequencies_hz[0]
        );
        out!(
            "  vehicle: {} ({:.1} kg), static axle loads {:?} N",
            v.model,
            v.total_mass_kg,
            v.static_axle_loads_n
                .iter()
                .map(|l| (l * 10.0).round() / 10.0)
                .collect::<Vec<_>>()
        );
        out!(
            "  run    : {} steps of {} s ({:.3} s simulated)",
            plan.steps,
            s.run.time_step,
            s.duration_s()
        );
    }
    Ok(())
}

fn default_out(scenario: &Path) -> PathBuf {
    let stem = scenario
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

fn cmd_run(a: &RunArgs) -> Result<(), CliError> {
    let describers = if a.transport == TransportKind::Shm {
        crate::scenario::Describers {
            vehicle: a
                .vehicle_proc
                .clone()
                .map_or_else(Default::default, crate::partitions::Describer::Process),
            bridge: a
                .bridge_proc
                .clone()
                .map_or_else(Default::default, crate::partitions::Describer::Process),
        }
    } else {
        Default::default()
    };
    let s = Scenario::load_with(&a.scenario.scenario, &a.scenario.overrides, &describers)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&a.scenario.scenario));
    let outcome = if a.monolithic {
        crate::monolithic::run_monolithic(&s)?
    } else {
        // `run::run` with a progress observer (a bar on a TTY for long crossings).
        let plan = RunPlan {
            diagnostics: a.diagnostics,
            ..RunPlan::new(&s)
        };
        let setup = crate::progress::Spinner::start(
            "setting up the slaves (bridge eigen-solve / factorisation)",
            !a.scenario.json,
        );
        let mut slaves =
            crate::transport::connect(a.transport, &plan.vehicle, &plan.bridge, &a.shm_options())
                .map_err(run::RunError::from)?;
        drop(setup);
        let mut bar = crate::progress::RunProgress::new(plan.steps, !a.scenario.json);
        let mut observers: [&mut dyn crate::observer::Observer; 1] = [&mut bar];
        run::simulate(&s, &plan, &mut slaves, &mut observers)
    };
    std::fs::create_dir_all(&out).map_err(|source| CliError::Io {
        path: out.clone(),
        source,
    })?;
    let reference = crate::progress::Spinner::start(
        "quasi-static reference and post-processing",
        !a.scenario.json,
    );
    let c = run::postprocess(&s, outcome)?;
    drop(reference);
    let transport = if a.monolithic {
        "monolithic"
    } else {
        a.transport.name()
    };
    let summary = Summary::of(
        &s,
        &c,
        &a.scenario.scenario.display().to_string(),
        transport,
    );
    output::write_run(&out, &c, &summary, a.diagnostics)
        .map_err(|(path, source)| CliError::Io { path, source })?;
    if a.scenario.json {
        out!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print_summary(&summary, &out);
    }
    match c.outcome.failure {
        None => Ok(()),
        Some(e) => Err(CliError::Run {
            out,
            error: e.into(),
        }),
    }
}

fn print_summary(s: &Summary, out: &Path) {
    let c = &s.coupling;
    out!("vbi {} — {}", s.vbi_version, s.scenario_file);
    out!(
        "  bridge : {:.2} m, f1 = {:.3} Hz; vehicle: {} ({:.0} kg)",
        s.bridge.length_m,
        s.bridge.frequencies_hz.first().copied().unwrap_or(f64::NAN),
        s.vehicle.model,
        s.vehicle.total_mass_kg
    );
    out!(
        "  run    : {} steps of {} s, {} coupling ({}), {:.2} iterations/step (max {})",
        s.steps,
        s.time_step_s,
        c.scheme,
        c.acceleration,
        c.iterations_mean,
        c.iterations_max
    );
    for m in &c.measures {
        out!(
            "           {}: met its limit in {} steps (worst {:.2} of it), its floor in {} (worst {:.2}), unmet in {}",
            m.measure,
            m.accepted_by_limit,
            m.worst_ratio_to_limit,
            m.accepted_by_floor,
            m.worst_ratio_to_floor,
            m.unmet
        );
    }
    out!(
        "  at x = {} m: max deflection dynamic {:.4} mm, static {:.4} mm → IM = {:.4}",
        s.output_point_m,
        s.impact.max_dynamic_deflection_m * 1e3,
        s.impact.max_static_deflection_m * 1e3,
        s.impact.impact_factor
    );
    out!(
        "               max moment dynamic {:.1} kN·m, static {:.1} kN·m → IM = {:.4}",
        s.impact.max_dynamic_moment_nm * 1e-3,
        s.impact.max_static_moment_nm * 1e-3,
        s.impact.impact_factor_moment
    );
    out!(
        "  status : {}; wall time {:.3} s; results in {}",
        s.status,
        s.wall_time_s,
        out.display()
    );
}

fn cmd_bench(a: &BenchArgs) -> Result<(), CliError> {
    let mut s = load(&a.scenario)?;
    let base = s.duration_s() - s.run.free_vibration;
    s.run.free_vibration = (a.simulated_time - base).max(0.0);
    let r = crate::bench::bench(
        &s,
        &ShmOptions::default(),
        a.exchanges,
        a.repeats,
        !a.no_loaded,
        a.batch as usize,
    )?;
    if a.scenario.json {
        out!("{}", serde_json::to_string(&r).expect("report serialises"));
        return Ok(());
    }
    out!(
        "vbi bench — {} ({} steps, {:.1} s simulated, {:.2} iterations/step, {} cores)",
        a.scenario.scenario.display(),
        r.steps,
        r.simulated_time_s,
        r.iterations_mean,
        r.cores
    );
    out!("  round trips, {} samples:", r.exchanges);
    out!(
        "    iceoryx2 u64 ping-pong   median {:>8.2} µs   p99 {:>8.2} µs",
        r.iceoryx_round_trip_median_us,
        r.iceoryx_round_trip_p99_us
    );
    out!(
        "    iceoryx2 three-process ring median {:>8.2} µs   p99 {:>8.2} µs   (orchestrator → vehicle → bridge \
         → orchestrator; best of {})",
        r.iceoryx_ring_median_us,
        r.iceoryx_ring_p99_us,
        r.repeats
    );
    out!(
        "    interface exchange, shm  median {:>8.2} µs   p99 {:>8.2} µs   ({:.2}× iceoryx2)",
        r.exchange_median_us,
        r.exchange_p99_us,
        r.exchange_over_iceoryx
    );
    out!(
        "    interface exchange, inproc median {:>6.2} µs",
        r.exchange_inproc_median_us
    );
    out!(
        "  hand-offs between processes per coupling iteration: {:.2} with the vehicle → bridge relay \
         (+ {:.2} reply read off the path), {:.2} without",
        r.handoffs_per_iteration,
        r.observed_replies_per_iteration,
        r.handoffs_per_iteration_no_relay
    );
    out!(
        "  per step: vehicle {:.2} µs, bridge {:.2} µs, coupling {:.2} µs, transport (shm − inproc) {:.2} µs",
        r.split.vehicle_us,
        r.split.bridge_us,
        r.split.coupling_us,
        r.split.transport_us
    );
    out!("  coupled crossing wall time (median of {}):", r.repeats);
    for w in std::iter::once(&r.idle).chain(r.loaded.as_ref()) {
        out!(
            "    {:<26} shm {:>7.4} s (no relay {:>7.4} s)   inproc {:>7.4} s   ratio {:.2} (no relay {:.2})",
            if w.neighbours == 0 {
                "idle".to_string()
            } else {
                format!("{} CPU-bound neighbours", w.neighbours)
            },
            w.shm_wall_time_s,
            w.shm_no_relay_wall_time_s,
            w.inproc_wall_time_s,
            w.ratio,
            w.ratio_no_relay
        );
    }
    out!(
        "    floor set by iceoryx2 alone    ratio {:.2}: the in-process time + {} hand-offs of a third \
         of the three-process ring ({:.2} µs each)",
        r.ratio_floor,
        r.handoffs,
        r.iceoryx_ring_median_us / 3.0
    );
    if let Some(b) = &r.batch {
        out!(
            "  a batch of {} crossings over one process pair (as `vbi sweep` runs them), per crossing: \
             shm {:.4} s (no relay {:.4} s)   inproc {:.4} s   ratio {:.2} (no relay {:.2}); \
             {:.3} messages per coupling iteration (no relay {:.3}); {}",
            b.runs,
            b.shm_wall_time_per_run_s,
            b.shm_no_relay_wall_time_per_run_s,
            b.inproc_wall_time_per_run_s,
            b.ratio,
            b.ratio_no_relay,
            b.messages_per_iteration,
            b.messages_per_iteration_no_relay,
            if b.same_history {
                "every history equal to the in-process one"
            } else {
                "HISTORIES DIFFER from the in-process run"
            }
        );
    }
    Ok(())
}

fn cmd_road_generate(a: &RoadGenerateArgs) -> Result<(), CliError> {
    let tracks = match a.coherence.as_str() {
        "identical" => "identical",
        "independent" => "independent",
        "exponential" => "coherent",
        other => {
            return Err(CliError::Usage(format!(
                "--coherence `{other}`: expected identical | independent | exponential"
            )))
        }
    };
    if !(1..=2).contains(&a.tracks) {
        return Err(CliError::Usage(format!(
            "--tracks {}: expected 1 or 2",
            a.tracks
        )));
    }
    if !(a.length > 0.0 && a.dx > 0.0 && a.dx < a.length) {
        return Err(CliError::Usage(
            "--length and --dx must be > 0 m with dx < length".into(),
        ));
    }
    let mut table = serde_json::json!({
        "profile": "iso8608",
        "seed": a.seed,
        "harmonics": a.harmonics,
        "tracks": tracks,
        "track_distance": a.track_distance,
    });
    if let Some(c) = &a.class {
        table["class"] = c.clone().into();
    }
    if let Some(g) = a.gd_n0 {
        table["gd_n0"] = g.into();
    }
    let g = crate::partitions::road_generate(&table, a.length, a.dx, a.tracks)
        .map_err(CliError::Usage)?;
    std::fs::write(&a.out, &g.csv).map_err(|source| CliError::Io {
        path: a.out.clone(),
        source,
    })?;
    if a.json {
        let j = serde_json::json!({"file": a.out, "gd_n0": g.gd_n0, "n0": g.n0, "rms_m": g.rms_m, "seed": a.seed, "points": g.points});
        out!("{j}");
    } else {
        out!(
            "wrote {} ({} m at {} m, Gd(n₀) = {:.3e} m³ at n₀ = {:.4} cycle/m, target RMS {:.3} mm)",
            a.out.display(),
            a.length,
            a.dx,
            g.gd_n0,
            g.n0,
            g.rms_m * 1e3
        );
    }
    Ok(())
}

fn cmd_road_classify(a: &RoadClassifyArgs) -> Result<(), CliError> {
    let track = match a.track.as_str() {
        "left" => 0,
        "right" => 1,
        other => {
            return Err(CliError::Usage(format!(
                "--track `{other}`: expected left | right"
            )))
        }
    };
    let band = [a.band[0], a.band[1]];
    let (c, svg) =
        crate::partitions::road_classify(&a.file, track, a.segment_length, band, a.plot.is_some())
            .map_err(CliError::Usage)?;
    if let (Some(p), Some(svg)) = (&a.plot, svg) {
        crate::plot::write_figure(p, &svg).map_err(|source| CliError::Io {
            path: p.clone(),
            source,
        })?;
    }
    if a.json {
        out!("{}", serde_json::to_string(&c).expect("serialises"));
    } else {
        out!(
            "{}: Gd(n₀ = 0.1) = {:.3e} m³ → ISO 8608 class {}; RMS {:.3} mm; free fit w = {:.2} ({} bins, {:.3}–{:.3} cycle/m)",
            a.file.display(),
            c.gd_n0,
            c.class,
            c.rms_m * 1e3,
            c.free_fit.1,
            c.bins,
            band[0],
            band[1]
        );
    }
    Ok(())
}

fn cmd_code(a: &CodeArgs) -> Result<(), CliError> {
    if !(a.frequency > 0.0 && a.span > 0.0) {
        return Err(CliError::Usage(
            "--frequency (Hz) and --span (m) must be > 0".into(),
        ));
    }
    let p = crate::codes::Provisions::new(a.frequency, a.span, a.axles);
    if a.json {
        out!("{}", serde_json::to_string(&p).expect("serialises"));
    } else {
        out!(
            "f1 = {} Hz, span = {} m, {} axles:",
            a.frequency,
            a.span,
            a.axles
        );
        out!("  JTG D60-2015          {:.4}", p.jtg_d60_2015);
        out!(
            "  AASHTO LRFD           {:.2} (fatigue {:.2}, deck joints {:.2})",
            p.aashto_lrfd,
            p.aashto_lrfd_fatigue,
            p.aashto_lrfd_deck_joints
        );
        out!("  AASHTO Standard       {:.4}", p.aashto_standard);
        out!("  CSA S6                {:.2}", p.csa_s6);
    }
    Ok(())
}

fn cmd_sweep(a: &SweepArgs) -> Result<(), CliError> {
    if let Some(SweepCommand::Merge { dirs, out }) = &a.merge {
        let n = crate::sweep::merge(dirs, out)?;
        out!("merged {n} runs into {}", out.display());
        return Ok(());
    }
    let sweep = a.sweep.as_ref().ok_or_else(|| {
        CliError::Usage(
            "vbi sweep SWEEP.toml --out DIR (or vbi sweep merge DIR... --out DIR)".into(),
        )
    })?;
    let out = a.out.clone().unwrap_or_else(|| default_out(sweep));
    let shard = match &a.shard {
        None => None,
        Some(text) => {
            let parsed = text.split_once('/').and_then(|(i, n)| {
                Some((
                    i.trim().parse::<usize>().ok()?,
                    n.trim().parse::<usize>().ok()?,
                ))
            });
            match parsed {
                Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Some((i, n)),
                _ => {
                    return Err(CliError::Usage(format!(
                        "--shard `{text}`: expected I/N with 1 ≤ I ≤ N"
                    )))
                }
            }
        }
    };
    if a.slurm {
        return cmd_sweep_slurm(a, sweep, &out);
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !a.json;
    let r = crate::sweep::run_sweep(
        sweep,
        &out,
        crate::sweep::SweepOptions {
            jobs,
            shard,
            limit: a.limit,
            progress,
            transport: a.transport,
            slaves: crate::sweep::SlaveBinaries::default(),
            batch: usize::try_from(a.batch).unwrap_or(1),
            batch_memory: a.batch_memory_mb.map(|mb| mb.saturating_mul(1_000_000)),
            stop: None,
        },
    )?;
    if a.json {
        out!("{}", serde_json::to_string(&r).expect("serialises"));
    } else {
        out!(
            "{}: {} runs in this share, {} already done, {} run now ({} failed) in {:.1} s \
             ({}{}); results in {}",
            sweep.display(),
            r.jobs,
            r.skipped,
            r.ran,
            r.failed,
            r.wall_time_s,
            r.transport.name(),
            if r.batch > 1 {
                format!(", {} runs per batch", r.batch)
            } else {
                String::new()
            },
            out.display()
        );
    }
    Ok(())
}

fn cmd_sweep_slurm(a: &SweepArgs, sweep: &Path, out: &Path) -> Result<(), CliError> {
    use crate::sweep::slurm;
    let opts = slurm::SlurmOptions {
        tasks: a.tasks,
        cpus_per_task: a.jobs.unwrap_or(1),
        sbatch_options: a.sbatch.clone(),
        setup: a.slurm_setup.clone(),
        vbi: None,
    };
    let scripts = slurm::write_scripts(sweep, out, &opts)?;
    let submitted = if a.submit {
        Some(slurm::submit(&scripts)?)
    } else {
        None
    };
    if a.json {
        out!(
            "{}",
            serde_json::json!({"scripts": scripts, "submitted": submitted})
        );
    } else {
        out!(
            "{}: {} runs in {} array tasks; wrote {} and {} (submit both with {})",
            sweep.display(),
            scripts.runs,
            scripts.tasks,
            scripts.array.display(),
            scripts.merge.display(),
            scripts.submit.display()
        );
        if let Some(s) = submitted {
            out!(
                "submitted: array job {} ({} tasks), merge job {} (afterok); results in {}",
                s.array_job,
                scripts.tasks,
                s.merge_job,
                out.display()
            );
        }
    }
    Ok(())
}

fn cmd_vehicle_info(a: &ScenarioArgs) -> Result<(), CliError> {
    let s = load(a)?;
    let (info, _) = run::describe_instantiated(&s)?;
    let info = &info;
    let modes: Vec<(f64, String)> = info
        .modes
        .iter()
        .map(|m| (m.frequency_hz, m.description.clone()))
        .collect();
    if a.json {
        let j = serde_json::json!({
            "model": info.model,
            "dof_names": info.dof_names,
            "total_mass_kg": info.total_mass_kg,
            "static_axle_loads_n": info.static_axle_loads_n,
            "frequencies_hz": modes.iter().map(|m| m.0).collect::<Vec<_>>(),
            "modes": modes.iter().map(|m| m.1.clone()).collect::<Vec<_>>(),
            "contact_points": info.contacts.len(),
            "wheelbase_m": info.wheelbase_m,
        });
        out!("{j}");
    } else {
        out!(
            "{}: {} ({} DOFs, {:.1} kg, {} contact points)",
            a.scenario.display(),
            info.model,
            info.dof_names.len(),
            info.total_mass_kg,
            info.contacts.len()
        );
        out!("  DOFs: {}", info.dof_names.join(", "));
        out!(
            "  static axle loads (front to rear): {} kN",
            info.static_axle_loads_n
                .iter()
                .map(|l| format!("{:.2}", l / 1e3))
                .collect::<Vec<_>>()
                .join(" / ")
        );
        for (f, d) in &modes {
            out!("  {f:>9.4} Hz  {d}");
        }
    }
    Ok(())
}

/// The FMU shared library: `$VBI_FMU_LIBRARY`, or `libvbi_vehicle.so` next to
/// `vbi` (cargo puts it there with `cargo build`, and in `deps/` when it is
/// built as a dependency, e.g. by `cargo test`).
fn fmu_library() -> PathBuf {
    if let Some(p) = std::env::var_os("VBI_FMU_LIBRARY") {
        return PathBuf::from(p);
    }
    let dir = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
        .unwrap_or_default();
    let here = dir.join("libvbi_vehicle.so");
    let deps = dir.join("deps").join("libvbi_vehicle.so");
    // The newer of the two (a `cargo test` after an old `cargo build`
    // refreshes only `deps/`).
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    match (mtime(&here), mtime(&deps)) {
        (Some(a), Some(b)) if b > a => deps,
        (None, Some(_)) => deps,
        _ => here,
    }
}

fn fmu_error(e: impl std::fmt::Display) -> CliError {
    CliError::Usage(e.to_string())
}

fn cmd_fmu_export(a: &FmuExportArgs) -> Result<(), CliError> {
    let s = load(&a.scenario)?;
    let plan = RunPlan::new(&s);
    let e = crate::partitions::fmu_export(&plan.vehicle, &fmu_library(), &a.out, !a.without_state)
        .map_err(fmu_error)?;
    if a.scenario.json {
        out!(
            "{}",
            serde_json::json!({
                "fmu": e.fmu,
                "model": e.model,
                "contacts": e.contacts,
                "parameters": e.parameters,
                "instantiation_token": e.instantiation_token,
            })
        );
    } else {
        out!(
            "wrote {} (FMI 3.0 Co-Simulation, {} vehicle, {} contacts, {} parameters, FMU state {})",
            a.out.display(),
            e.model,
            e.contacts,
            e.parameters.len(),
            if a.without_state { "not supported" } else { "get/set/serialize" }
        );
    }
    Ok(())
}

/// The raw `[vehicle]` table of a scenario file (for FMU mappings).
fn vehicle_table(scenario: Option<&PathBuf>) -> Result<Option<serde_json::Value>, CliError> {
    let Some(path) = scenario else {
        return Ok(None);
    };
    Ok(crate::scenario::raw_table(path, "vehicle")?)
}

fn cmd_fmu_info(a: &FmuInfoArgs) -> Result<(), CliError> {
    let vehicle = vehicle_table(a.scenario.as_ref())?;
    let s = crate::partitions::fmu_info(&a.fmu, vehicle.as_ref()).map_err(fmu_error)?;
    if a.json {
        out!("{}", serde_json::to_string(&s).expect("serialisable"));
        return Ok(());
    }
    let d = &s.description;
    let c = &d.capabilities;
    let yes = |b: bool| if b { "yes" } else { "no" };
    out!(
        "{}: `{}` (FMI {}, {}), {} variables, {} parameters",
        a.fmu.display(),
        d.model_name,
        d.fmi_version,
        d.generation_tool
            .as_deref()
            .unwrap_or("generation tool not given"),
        d.variables.len(),
        s.parameters.len()
    );
    out!(
        "  capabilities: get/set FMU state {} (implicit coupling needs it), serialize {}, variable step size {} (retry-smaller-step needs it), only one instance per process {}",
        yes(c.can_get_and_set_fmu_state),
        yes(c.can_serialize_fmu_state),
        yes(c.can_handle_variable_communication_step_size),
        yes(c.can_be_instantiated_only_once_per_process)
    );
    for v in &d.variables {
        out!(
            "  {:<12} {:<8} {:<10} {} = {}{}",
            format!("{:?}", v.causality),
            v.kind,
            v.variability,
            v.name,
            v.start.as_deref().unwrap_or("—"),
            v.unit
                .as_deref()
                .map(|u| format!(" {u}"))
                .unwrap_or_default()
        );
    }
    let m = &s.mapping;
    out!(
        "  vbi mapping ({}): {} contacts, monitors [{}], inputs at the {} ({})",
        m.source,
        m.contacts.len(),
        m.monitors.join(", "),
        match m.input_timing {
            crate::partitions::InputTiming::StartOfStep => "start of the step",
            crate::partitions::InputTiming::EndOfStep => "end of the step",
        },
        m.input_timing_source
    );
    for (i, (x, y, axle)) in m.contacts.iter().enumerate() {
        out!("    contact {i}: x = {x:+.3} m, y = {y:+.3} m, axle {axle}");
    }
    for p in &m.problems {
        out!("    problem: {p}");
    }
    Ok(())
}

fn cmd_fmu_simulate(a: &FmuSimulateArgs) -> Result<(), CliError> {
    let io = |path: &PathBuf| {
        let path = path.clone();
        move |source| CliError::Io {
            path: path.clone(),
            source,
        }
    };
    let text = std::fs::read_to_string(&a.inputs).map_err(io(&a.inputs))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| CliError::Usage(format!("{}: empty", a.inputs.display())))?
        .split(',')
        .map(|c| c.trim().to_owned())
        .collect();
    if header.first().map(String::as_str) != Some("time") {
        return Err(CliError::Usage(format!(
            "{}: the first column must be `time`",
            a.inputs.display()
        )));
    }
    let mut table = Vec::new();
    for (k, l) in lines.enumerate() {
        let row: Result<Vec<f64>, _> = l.split(',').map(|c| c.trim().parse::<f64>()).collect();
        let row = row.map_err(|e| {
            CliError::Usage(format!("{}: data row {}: {e}", a.inputs.display(), k + 1))
        })?;
        if row.len() != header.len() {
            return Err(CliError::Usage(format!(
                "{}: data row {} has {} values, the header {}",
                a.inputs.display(),
                k + 1,
                row.len(),
                header.len()
            )));
        }
        table.push(row);
    }
    let vehicle = vehicle_table(a.scenario.as_ref())?;
    let outputs = if a.outputs.is_empty() {
        crate::partitions::fmu_forces(&a.fmu, vehicle.as_ref()).map_err(fmu_error)?
    } else {
        a.outputs.clone()
    };
    let mut parameters = std::collections::BTreeMap::new();
    for p in &a.parameters {
        let (k, v) = p
            .split_once('=')
            .and_then(|(k, v)| Some((k.trim(), v.trim().parse::<f64>().ok()?)))
            .ok_or_else(|| {
                CliError::Usage(format!(
                    "--parameter `{p}`: expected NAME=VALUE with a number"
                ))
            })?;
        parameters.insert(k.to_owned(), v);
    }
    let rows = crate::partitions::fmu_simulate(
        &a.fmu,
        vehicle.as_ref(),
        &parameters,
        &header[1..],
        &outputs,
        &table,
    )
    .map_err(fmu_error)?;
    let mut out = String::from("time");
    for o in &outputs {
        out.push(',');
        out.push_str(o);
    }
    out.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(&a.out, out).map_err(io(&a.out))?;
    Ok(())
}
