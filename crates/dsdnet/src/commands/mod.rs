pub mod dmp;
mod dmp_demo;
pub mod generate;
pub mod train;
