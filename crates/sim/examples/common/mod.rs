//! The arguments the diagnostic examples share: `[OBJECTS] [N] [TOML overrides]`, the overrides
//! with `;` for newlines (e.g. `'[sim];solver_iterations = 2'`).

use proprio_sim::{select_objects, ObjectSpec, SimConfig};

pub struct ExampleArgs {
    pub objects: Vec<ObjectSpec>,
    /// Seeds, episodes per object, or one seed: what the example says its number is.
    pub n: u64,
    pub cfg: SimConfig,
}

/// Parses the command line; a bad argument stops the example with a message.
pub fn example_args(default_objects: &str, default_n: u64) -> ExampleArgs {
    let arg = |i: usize| std::env::args().nth(i);
    let objects = arg(1).unwrap_or_else(|| default_objects.into());
    let n = match arg(2) {
        Some(s) => s
            .parse()
            .unwrap_or_else(|_| panic!("the second argument must be a whole number, not `{s}`")),
        None => default_n,
    };
    let over = arg(3).unwrap_or_default();
    let cfg = SimConfig::from_toml_overrides(&over.replace(';', "\n"))
        .unwrap_or_else(|e| panic!("overrides `{over}`: {e}"));
    let objects = select_objects(&objects).unwrap_or_else(|e| panic!("objects `{objects}`: {e}"));
    ExampleArgs { objects, n, cfg }
}
