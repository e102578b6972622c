pub mod files;
pub mod serve;
