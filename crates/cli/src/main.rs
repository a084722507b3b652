//! `proprio`: kinesthetic in-hand object recognition from the command line.
//!
//! This binary only parses arguments and calls the library crates; see ARCHITECTURE.md.

mod args;
mod cmd_bag;
mod cmd_calibrate;
mod cmd_convert;
mod cmd_eval;
mod cmd_hand;
mod cmd_live;
mod cmd_recognize;
mod cmd_record;
mod cmd_replay;
mod cmd_reproduce;
mod cmd_sim;
mod cmd_train;
mod cmd_virtual;
mod common;
mod model_args;
mod progress;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use args::{CalibrationArgs, CertaintyReportArgs, DataArgs, DeviceArgs, PipelineArgs, StopArgs};
use model_args::ModelArgs;

/// Recognize the object an underactuated hand holds from its actuator signals alone
/// (angles, torques, actions), as in "Kinesthetic-based In-Hand Object Recognition with an
/// Underactuated Robotic Hand".
#[derive(Parser, Debug)]
#[command(
    name = "proprio",
    version,
    propagate_version = true,
    max_term_width = 100
)]
struct Cli {
    /// Worker threads (default: all cores)
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Convert a recording (CSV, gzip CSV, UEA .ts, Parquet, ROS 2 bag) to proprio's Parquet format
    Convert {
        /// Input file (a ROS 2 bag: a .mcap file or a rosbag2 directory)
        input: PathBuf,
        /// Output file (.parquet)
        output: PathBuf,
        #[command(flatten)]
        data: DataArgs,
        #[command(flatten)]
        bag: cmd_bag::BagArgs,
    },
    /// Train a recognizer and save it as one model file
    Train {
        /// Training data
        #[arg(long, value_name = "FILE")]
        data: PathBuf,
        /// Model file to write
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        pipeline: PipelineArgs,
        #[command(flatten)]
        calibration: CalibrationArgs,
        #[command(flatten)]
        columns: DataArgs,
    },
    /// Score a model on labelled episodes: single windows and the majority vote
    Eval {
        /// Model file
        #[arg(long, value_name = "FILE")]
        model: PathBuf,
        /// Test data (CSV columns default to those the model was trained on)
        #[arg(long, value_name = "FILE")]
        data: PathBuf,
        /// Vote over each episode's first K windows (default: all)
        #[arg(long, value_name = "K")]
        vote_windows: Option<usize>,
        /// Print exactly one JSON object
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        report: CertaintyReportArgs,
        #[command(flatten)]
        device: DeviceArgs,
        #[command(flatten)]
        columns: DataArgs,
    },
    /// Cross-validate with whole groups (e.g. action plans) held out
    Cv {
        /// Data
        #[arg(long, value_name = "FILE")]
        data: PathBuf,
        /// Number of folds
        #[arg(long, default_value_t = 5, value_name = "K")]
        folds: usize,
        /// Vote over each episode's first K windows (default: all)
        #[arg(long, value_name = "K")]
        vote_windows: Option<usize>,
        /// Print exactly one JSON object
        #[arg(long)]
        json: bool,
        /// Open set: leave each object out of training in turn and score how well the
        /// certainty tells its episodes from the known objects' (AUROC)
        #[arg(long)]
        open_set: bool,
        /// With --open-set: the certainty below which an episode is called unknown
        #[arg(long, value_name = "P", default_value_t = proprio_recognition::cv::OPEN_SET_REJECT_BELOW)]
        reject_below: f64,
        #[command(flatten)]
        report: CertaintyReportArgs,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        pipeline: PipelineArgs,
        #[command(flatten)]
        calibration: CalibrationArgs,
        #[command(flatten)]
        columns: DataArgs,
    },
    /// Simulate kinesthetic episodes of the hand with the physics simulator
    Simulate(cmd_sim::SimulateArgs),
    /// Draw a simulated episode: the hand, tendons and object over a strip of frames
    Render(cmd_sim::RenderArgs),
    /// Compare replayed episodes with their recordings, step by step (NRMSE per channel)
    Fidelity(cmd_replay::FidelityArgs),
    /// Fit the simulator's parameters to a recording by replaying it (CMA-ES)
    Calibrate(cmd_calibrate::CalibrateArgs),
    /// Emulate the hand's two servos on a pseudo-terminal, moved by the physics simulator
    VirtualHand(cmd_virtual::VirtualHandArgs),
    /// Recognize the object in a hand live: grasp, run an action plan, stop when certain
    Live(cmd_live::LiveArgs),
    /// Record labelled episodes on a hand: grasp, plan, release, reset; repeat
    Record(cmd_record::RecordArgs),
    /// Rerun the paper's experiments (tables, figures) and write a report
    Reproduce(cmd_reproduce::ReproduceArgs),
    /// Simulate a small data set, train, evaluate with the vote, recognize step by step
    Demo(cmd_reproduce::DemoArgs),
    /// Recognize step by step, as the hand would in real time: one line per step
    Recognize {
        /// Model file
        #[arg(long, value_name = "FILE")]
        model: PathBuf,
        /// Data file, or `-` for CSV rows on standard input
        #[arg(long, value_name = "FILE|-")]
        data: PathBuf,
        /// Only this episode (default: every episode)
        #[arg(long, value_name = "ID")]
        episode: Option<String>,
        /// Also write the newest window's class probabilities, one column `p_CLASS` per class,
        /// at full precision (each value reads back as the same float)
        #[arg(long)]
        probabilities: bool,
        #[command(flatten)]
        stop: StopArgs,
        #[command(flatten)]
        device: DeviceArgs,
        #[command(flatten)]
        columns: DataArgs,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: --threads {n}: {e}");
            return ExitCode::FAILURE;
        }
    }
    let result = match cli.command {
        Command::Convert {
            input,
            output,
            data,
            bag,
        } => cmd_convert::convert(&input, &output, &data, &bag),
        Command::Train {
            data,
            out,
            model,
            pipeline,
            calibration,
            columns,
        } => cmd_train::train(&data, &out, &model, &pipeline, &calibration, &columns),
        Command::Eval {
            model,
            data,
            vote_windows,
            json,
            report,
            device,
            columns,
        } => cmd_eval::eval(
            &model,
            &data,
            vote_windows,
            json,
            &report,
            &device,
            &columns,
        ),
        Command::Cv {
            data,
            folds,
            vote_windows,
            json,
            open_set,
            reject_below,
            report,
            model,
            pipeline,
            calibration,
            columns,
        } => cmd_eval::cv(
            &cmd_eval::CvArgs {
                data,
                folds,
                vote_windows,
                json,
                open_set,
                reject_below,
                report,
            },
            &model,
            &pipeline,
            &calibration,
            &columns,
        ),
        Command::Simulate(args) => cmd_sim::simulate(&args),
        Command::Render(args) => cmd_sim::render(&args),
        Command::Fidelity(args) => cmd_replay::fidelity(&args),
        Command::Calibrate(args) => cmd_calibrate::calibrate(&args),
        Command::VirtualHand(args) => cmd_hand::finish(cmd_virtual::virtual_hand(&args)),
        Command::Live(args) => cmd_hand::finish(cmd_live::live(&args)),
        Command::Record(args) => cmd_hand::finish(cmd_record::record(&args)),
        Command::Reproduce(args) => cmd_reproduce::run(&args),
        Command::Demo(args) => cmd_reproduce::demo(&args),
        Command::Recognize {
            model,
            data,
            episode,
            probabilities,
            stop,
            device,
            columns,
        } => cmd_recognize::recognize(
            &model,
            &data,
            episode.as_deref(),
            probabilities,
            &stop,
            &device,
            &columns,
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", args::render_error(&e));
            ExitCode::FAILURE
        }
    }
}
