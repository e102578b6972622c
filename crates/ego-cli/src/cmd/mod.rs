//! One module per subcommand, each with `Args::run`.

pub mod act;
pub mod f1;
pub mod parse;
pub mod prompt;
pub mod sample_indices;
