//! Simulates one episode of an object and draws it:
//! `cargo run --release -p proprio-sim --example render -- [OBJECT] [OUT.png] [SEED] [FRAMES]`.

use proprio_sim::episode::{run_object_episode, EpisodeOptions, Session};
use proprio_sim::render::{frame_steps, render_episode, EpisodeView};
use proprio_sim::*;
use rand::SeedableRng;

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "duck".into());
    let out = args.next().unwrap_or_else(|| "episode.png".into());
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let frames: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(6);
    let cfg = SimConfig::default();
    let object = select_objects(&name).expect("object").remove(0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let opts = EpisodeOptions {
        plan: ActionPlan::random(&cfg.episode.plan_params(), 100, &mut rng),
        session: Session::ideal(),
        noise: true,
    };
    let ep = run_object_episode(&cfg, &object, &opts, seed);
    let view = EpisodeView::from_sim(&ep, format!("{name} (seed {seed})"), Some(object));
    render_episode(
        &cfg,
        &view,
        &frame_steps(view.states.len(), frames),
        out.as_ref(),
    )
    .expect("render");
    println!(
        "wrote {out}: {} states, {}",
        ep.len(),
        ep.end_reason.as_str()
    );
}
