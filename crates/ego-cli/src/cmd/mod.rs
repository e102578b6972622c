//! One module per subcommand, each with `Args::run`.

pub mod act;
pub mod bench;
pub mod bounds;
pub mod data;
pub mod data_egotaskqa;
pub mod data_export;
pub mod data_poses;
pub mod data_sim;
pub mod data_vlnce;
pub mod episode_args;
pub mod f1;
pub mod generate;
pub mod parse;
pub mod plan;
pub mod prompt;
pub mod run;
pub mod run_robot;
pub mod sample_indices;
pub mod serve;
pub mod serve_stream;
pub mod sim;
pub mod sim_episodes;
pub mod sim_render;
pub mod sim_replay;
