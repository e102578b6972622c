//! One module per subcommand, each with `Args::run`.

pub mod f1;
pub mod parse;
