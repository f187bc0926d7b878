//! `pendubot`: runs the paper's experiment (Section V, ERRATA.md) with the bundled
//! plant driving the controller in lockstep, and writes `trace.csv`,
//! `metrics.json` and plots.

mod config;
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
    let result = lockstep::run(&experiment, link.as_mut())?;

    output::write_all(&args.out, &result, !args.no_plots).map_err(anyhow::Error::msg)?;
    if args.json {
        println!("{}", output::metrics_json(&result.metrics));
        // stdout carries only the JSON; the link's report goes to stderr.
        for (name, value) in link.report() {
            eprintln!("{name}: {value}");
        }
    } else {
        output::print_summary(&args.out, &result, !args.no_plots, &link.report());
    }
    Ok(())
}
