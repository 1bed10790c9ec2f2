//! `sera`: the command-line tool. Parsing and printing live here; every computation is a
//! library call (each subcommand's step is in `sera-pipeline`). Errors are printed with their full context
//! chain and exit with status 2; a broken pipe is not an error.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod bench;
mod dataset_cmd;
mod demo;
mod graph_cmd;
mod input;
mod mpnet_cmd;
mod place_cmd;
mod replay_cmd;
#[cfg(feature = "rerun")]
mod rerun_log;
mod robot_cmd;
mod run_cmd;
mod scene_cmd;
mod table1;
mod vae_cmd;

/// Reactive whole-body obstacle avoidance between collaborating robot arms (SERA).
#[derive(Debug, Parser)]
#[command(name = "sera", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the main job on the built-in default scene and print what it found.
    Demo(demo::DemoArgs),
    /// Forward kinematics: the world pose of every link.
    Fk(robot_cmd::FkArgs),
    /// Inverse kinematics: joint values that reach a position (and optional orientation).
    Ik(robot_cmd::IkArgs),
    /// Collision check and clearance of a two-arm configuration.
    Check(scene_cmd::CheckArgs),
    /// Scene utilities.
    #[command(subcommand)]
    Scene(scene_cmd::SceneCommand),
    /// Generate a labelled dataset of synchronous dual-arm motion (Parquet or CSV).
    Generate(dataset_cmd::GenerateArgs),
    /// Dataset utilities.
    #[command(subcommand)]
    Dataset(dataset_cmd::DatasetCommand),
    /// Choose sensor sites from a dataset (paper method and greedy coverage), with plots.
    PlaceSensors(place_cmd::PlaceArgs),
    /// Train the VAE on a dataset.
    Train(vae_cmd::TrainArgs),
    /// Train the MPNet baseline on expert demonstrations made in the default scenes.
    TrainMpnet(mpnet_cmd::TrainMpnetArgs),
    /// Evaluate a trained VAE on its held-out split (report and plots in the model dir).
    EvaluateVae(vae_cmd::EvaluateArgs),
    /// Build the latent roadmap of arm_2 from a trained model.
    BuildGraph(graph_cmd::BuildArgs),
    /// Plan arm_2 from a start to a goal on a roadmap.
    Plan(graph_cmd::PlanArgs),
    /// Run closed-loop episodes: SERA's controller on arm_2 against arm_1.
    Run(run_cmd::RunArgs),
    /// An episode of `sera run --out` as an HTML page with its 3-D replay.
    Replay(replay_cmd::ReplayArgs),
    /// Benchmarks that print one JSON object.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => demo::run(&a),
        Command::Fk(a) => robot_cmd::fk(&a),
        Command::Ik(a) => robot_cmd::ik(&a),
        Command::Check(a) => scene_cmd::check(&a),
        Command::Scene(c) => scene_cmd::run(&c),
        Command::Generate(a) => dataset_cmd::generate(&a),
        Command::Dataset(c) => dataset_cmd::run(&c),
        Command::PlaceSensors(a) => place_cmd::run(&a),
        Command::Train(a) => vae_cmd::train(&a),
        Command::TrainMpnet(a) => mpnet_cmd::train(&a),
        Command::EvaluateVae(a) => vae_cmd::evaluate_vae(&a),
        Command::BuildGraph(a) => graph_cmd::build(&a),
        Command::Plan(a) => graph_cmd::plan(&a),
        Command::Run(a) => run_cmd::run(&a),
        Command::Replay(a) => replay_cmd::run(&a),
        Command::Bench(c) => bench::run(&c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.chain()
                .filter_map(|c| c.downcast_ref::<std::io::Error>())
                .any(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
