//! `pendubot`: runs the paper's experiment (Section V, ERRATA.md) with the bundled
//! plant driving the controller in lockstep, and writes `trace.csv`,
//! `metrics.json` and plots.

mod config;
mod friction_analysis;
mod friction_controllability;
mod link;
mod output;
mod plots;
mod robustness;
mod robustness_plots;
#[cfg(feature = "service")]
mod service_link;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use link::LinkArgs;

/// The Pendubot ADRC experiment.
#[derive(Debug, Parser)]
#[command(name = "pendubot", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the experiment and write trace.csv, metrics.json and plots.
    Run(RunArgs),
    /// Print every parameter of `--config` with its default, as TOML.
    Config,
    /// The robustness benchmark (RealAIGym's six families) of the ADRC and the
    /// baselines: runs.csv, scores.json and figures.
    Robustness(robustness::RobustnessArgs),
    /// Why friction on joint 2 loses the Pendubot: the eigenvalues of the
    /// controller closed around the linearised plant with friction, and a figure.
    FrictionAnalysis(friction_analysis::FrictionArgs),
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// Directory for trace.csv, metrics.json and the plots.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    /// Print the metrics as JSON on stdout instead of the summary table.
    #[arg(long)]
    json: bool,
    /// Simulated time (s) (default: the configuration's, 50 s); at least one
    /// sample, at most 10^7 samples (10^4 s at the default 1 ms).
    #[arg(long, allow_hyphen_values = true, value_parser = config::parse_duration)]
    duration: Option<f64>,
    /// Run without the disturbance pulses on link 2.
    #[arg(long)]
    no_disturbance: bool,
    /// TOML file with any parameter of plant, sensor, controller, trajectory and
    /// experiment (`pendubot config` prints them all with their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    #[command(flatten)]
    link: LinkArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(&args),
        Command::Robustness(args) => robustness::main(&args),
        Command::FrictionAnalysis(args) => friction_analysis::main(&args),
        Command::Config => {
            print!("{}", config::defaults_toml());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error names its cause in its own message: `{e}`, not the chain.
            eprintln!("pendubot: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let mut experiment = match &args.config {
        Some(path) => config::load(path).map_err(anyhow::Error::msg)?,
        None => lockstep::ExperimentConfig::default(),
    };
    if let Some(duration) = args.duration {
        experiment.experiment.duration = duration;
    }
    if args.no_disturbance {
        experiment.experiment.disturbances.clear();
    }
    // Every value is checked before anything connects, runs or is written.
    experiment.validate()?;
    config::check_length(&experiment).map_err(anyhow::Error::msg)?;

    #[cfg(feature = "service")]
    {
        // Checks the rig's flags (also that none is given without --rig).
        let options = service_link::rig_options(&args.link.service, &experiment)?;
        if args.link.service.rig {
            return run_rig(args, &experiment, options);
        }
    }
    #[cfg(feature = "service")]
    if args.link.controller != link::ControllerKind::Zenoh
        && args.link.controller != link::ControllerKind::Iceoryx2
        && !args.link.service.realtime_knobs.to_args().is_empty()
    {
        anyhow::bail!("--cpu, --rt-priority and --mlockall need --controller zenoh or iceoryx2");
    }

    // A run of `pendubot robustness` written as a config ([robustness]) names its
    // controller: the baselines run in this process.
    let mut link = match experiment.robustness.as_ref().map(|r| r.controller.as_str()) {
        Some(name) if name != "adrc" && name != "adrc-zoh" => {
            if args.link.controller != link::ControllerKind::Inproc {
                anyhow::bail!(
                    "[robustness] controller = {name:?} runs only in this process (--controller inproc)"
                );
            }
            baselines::link(name, &experiment).map_err(anyhow::Error::msg)?
                as Box<dyn lockstep::ControllerLink>
        }
        _ => link::open(&args.link, &experiment)?,
    };
    let mut result = lockstep::run(&experiment, link.as_mut())?;
    result.metrics.realtime = link.realtime_stats();
    report(args, &result, &link.report())
}

/// Writes trace.csv, metrics.json and the plots, and prints the summary (or the
/// JSON).
fn report(
    args: &RunArgs,
    result: &lockstep::RunOutput,
    link_report: &[(String, String)],
) -> anyhow::Result<()> {
    output::write_all(&args.out, result, !args.no_plots).map_err(anyhow::Error::msg)?;
    if args.json {
        println!("{}", output::metrics_json(&result.metrics));
        // stdout carries only the JSON; the link's report goes to stderr.
        for (name, value) in link_report {
            eprintln!("{name}: {value}");
        }
    } else {
        output::print_summary(&args.out, result, !args.no_plots, link_report);
    }
    Ok(())
}

/// `--rig`: the experiment as a rig runs it; the trace and metrics are written
/// even when the rig stopped early, and then the run ends with its error.
#[cfg(feature = "service")]
fn run_rig(
    args: &RunArgs,
    experiment: &lockstep::ExperimentConfig,
    options: lockstep::RigOptions,
) -> anyhow::Result<()> {
    if experiment.robustness.is_some() {
        anyhow::bail!("--rig runs the ADRC of the service; a [robustness] run is not one");
    }
    let link = link::open_service(&args.link, experiment)?;
    let (run, link_report) = service_link::run_rig(options, experiment, link)?;
    let result = lockstep::RunOutput {
        trace: run.trace,
        metrics: run.metrics,
    };
    report(args, &result, &link_report)?;
    match run.stopped {
        None => Ok(()),
        Some(e) => Err(anyhow::anyhow!(
            "the rig stopped: {e} (trace.csv and metrics.json up to there are in {})",
            args.out.display()
        )),
    }
}
